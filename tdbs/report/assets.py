"""The scripts and styles a report page inlines: plotly.js (vendored), meshcat's viewer, ours.

plotly.js is the npm package ``plotly.js-basic-dist-min`` (scatter, bar and pie traces, 1.2 MB
minified; MIT licence), kept in ``vendor/`` as npm ships it (``vendor/README.md`` says how to
refresh it). Its text names a few web addresses that a page of ours never loads: defaults of
features the basic bundle lacks or our config turns off (map tiles, "send to the cloud", the
logo's link) and links in its error messages. :func:`plotly_script` drops their scheme
(``https://cdn.plot.ly/`` becomes ``cdn.plot.ly/``), so that a page holds no outside address at
all; the XML namespace names (``http://www.w3.org/2000/svg``, identifiers, never fetched) are
kept, as plotly's SVG needs them.
"""

from __future__ import annotations

import html as _html
import json
import re
from functools import cache
from pathlib import Path

__all__ = ["plotly_script", "page_script", "page_style", "json_script", "html_page",
           "PLOTLY_VERSION"]

HERE = Path(__file__).parent
#: the vendored plotly.js-basic-dist-min
PLOTLY_VERSION = "4.2.0"
_OUTSIDE = re.compile(r"https?://(?!www\.w3\.org/)")


@cache
def plotly_script() -> str:
    """plotly.js' basic bundle, its outside addresses made inert (see the module docstring)."""
    text = (HERE / "vendor" / "plotly-basic.min.js").read_text(encoding="utf-8")
    return _OUTSIDE.sub("", text)


def page_script(name: str) -> str:
    """Our own script ``name`` (``run.js``, ``study.js``, ``common.js``)."""
    return (HERE / name).read_text(encoding="utf-8")


def page_style() -> str:
    return (HERE / "report.css").read_text(encoding="utf-8")


def json_script(value) -> str:
    """``value`` as JSON that can sit inside a ``<script>`` element (no ``</`` in it)."""
    return json.dumps(value, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")


def html_page(*, title: str, facts: str, generator: str, body: str, scripts) -> str:
    """A report page: our style, a header with ``title`` and ``facts`` (escaped), ``body``
    (markup), then each of ``scripts`` (JavaScript text) inline, in order."""
    head = ["<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
            f'<meta name="generator" content="{_html.escape(generator)}">',
            f"<title>{_html.escape(title)}</title>", f"<style>\n{page_style()}</style>",
            "</head>", "<body>",
            f'<header><h1>{_html.escape(title)}</h1><span class="facts">'
            f"{_html.escape(facts)}</span></header>", body]
    return "\n".join(head + [f"<script>\n{s}\n</script>" for s in scripts]
                     + ["</body>", "</html>", ""])
