"""Helpers of the headless-Chromium report tests (the comparison and the campaign reports)."""

import os
import shutil


def chromium():
    """The Chromium executable, or None."""
    return shutil.which("chromium") or (
        "/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None
    )


CHECK_SCRIPT = (
    "<script>window.addEventListener('load',function(){var im=document.images,n=0;"
    "for(var k=0;k<im.length;k++){if(im[k].complete&&im[k].naturalWidth>0)n++;}"
    "var d=document.createElement('div');d.id='imgcheck';"
    "d.textContent='IMAGES LOADED '+n+' OF '+im.length;document.body.appendChild(d);});"
    "</script>"
)
"""Appended to a report page: counts the images that loaded, for the dumped DOM to show."""
