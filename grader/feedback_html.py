"""Feedback HTML whose math is typeset without a network: MathML written when the feedback is generated.

nbgrader's feedback template loads MathJax from a CDN, so a course server
without internet access, or a student reading the feedback offline, sees
the LaTeX source (``$$S_f = \\mathrm{diag}(...)$$``). :class:`OfflineMathHTMLExporter`
(``c.GenerateFeedback.exporter_class`` in the course's ``nbgrader_config.py``)
converts each ``$...$`` and ``$$...$$`` of the rendered Markdown into MathML
(``latex2mathml``), which browsers display natively, and drops the MathJax
script. Code cells and outputs are left as they are.
"""

from __future__ import annotations

import html
import re

from latex2mathml.converter import convert
from nbconvert.exporters import HTMLExporter

# a rendered Markdown cell: nbconvert's classic template (nbgrader's feedback) or its lab template
MARKDOWN_BLOCK = re.compile(
    r'(<div class="[^"]*\b(?:text_cell_render|jp-RenderedMarkdown)\b[^"]*"[^>]*>)(.*?)(</div>)', re.S
)
TAG = re.compile(r"(<[^>]*>)")
# $$...$$ (display) first, then $...$ (inline, not across paragraphs, not an escaped \$)
DISPLAY_MATH = re.compile(r"\$\$(.+?)\$\$", re.S)
INLINE_MATH = re.compile(r"(?<![\\$])\$(?!\$)([^$<>]+?)(?<!\\)\$")
ENVIRONMENT_MATH = re.compile(r"\\begin\{(equation\*?|align\*?)\}(.+?)\\end\{\1\}", re.S)
MATHJAX_SCRIPTS = re.compile(
    r'<script[^>]*type="text/x-mathjax-config"[^>]*>.*?</script>|<script[^>]*src="[^"]*mathjax[^"]*"[^>]*>\s*</script>',
    re.S | re.I,
)


def _mathml(latex: str, display: str) -> str:
    source = html.unescape(latex).strip()
    try:
        return convert(source, display=display)
    except Exception:  # noqa: BLE001 - math it cannot convert stays as its source, as it was
        return html.escape(f"$${source}$$" if display == "block" else f"${source}$")


def _typeset_text(text: str) -> str:
    text = DISPLAY_MATH.sub(lambda m: _mathml(m.group(1), "block"), text)
    text = ENVIRONMENT_MATH.sub(lambda m: _mathml(m.group(2), "block"), text)
    return INLINE_MATH.sub(lambda m: _mathml(m.group(1), "inline"), text)


def typeset_math(text: str) -> str:
    """``text`` (HTML of rendered Markdown) with the LaTeX math of its text replaced by MathML (tags untouched)."""
    parts = TAG.split(text)
    return "".join(part if TAG.fullmatch(part) else _typeset_text(part) for part in parts)


def offline_math(page: str) -> str:
    """A whole HTML page with the math of its Markdown cells typeset as MathML and MathJax removed."""
    page = MARKDOWN_BLOCK.sub(lambda m: m.group(1) + typeset_math(m.group(2)) + m.group(3), page)
    return MATHJAX_SCRIPTS.sub("", page)


class OfflineMathHTMLExporter(HTMLExporter):
    """nbconvert's HTML exporter whose output needs no network for its math."""

    def from_notebook_node(self, nb, resources=None, **kw):
        output, resources = super().from_notebook_node(nb, resources=resources, **kw)
        return offline_math(output), resources
