"""``fahvctl campaign``: Monte-Carlo and envelope campaigns.

Minimal hook until the ``run`` and ``show`` subcommands land: only ``report``
(:mod:`fahvctl.commands.campaign_report`).
"""

from __future__ import annotations


def register(sub) -> None:
    """Add ``campaign`` and its subcommands."""
    from fahvctl.commands.campaign_report import add_report_parser

    p = sub.add_parser("campaign", help="Monte-Carlo and envelope campaigns")
    campaign_sub = p.add_subparsers(dest="campaign", required=True, metavar="ACTION")
    add_report_parser(campaign_sub)
