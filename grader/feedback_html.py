"""Feedback HTML whose math is typeset without a network: MathML written when the feedback is generated.

nbgrader's feedback template loads MathJax from a CDN, so a course server
without internet access, or a student reading the feedback offline, sees
the LaTeX source (``$$S_f = \\mathrm{diag}(...)$$``). :class:`OfflineMathHTMLExporter`
(``c.GenerateFeedback.exporter_class`` in the course's ``nbgrader_config.py``)
converts each ``$...$`` and ``$$...$$`` of the rendered Markdown into MathML
(``latex2mathml``), which browsers display natively, and drops the MathJax
script. Code cells and outputs are left as they are.

It also makes the page faster without changing a byte of it. nbconvert's
``HTMLExporter`` re-parses every rendered page with BeautifulSoup (to add
alternative text to images and focus to Lab cells) and writes it out again:
about 60 % of the time of a page. :func:`soup_pass` does the same pass one
cell at a time and remembers the result of each cell's HTML, so a cell the
class shares (the lab's text and code, the same in every student's
notebook) is parsed once per process; the syntax highlighting of a cell's
code and the MathML of a formula are remembered the same way. A page whose
cells are not each a strictly nested piece of HTML (a student's raw HTML
that leaves a tag open, say) goes through BeautifulSoup whole, as before.
``tests/test_nbgrader.py`` compares the pages with nbconvert's own.
"""

from __future__ import annotations

import html
import json
import re
from collections import OrderedDict

from bs4 import BeautifulSoup, Comment
from bs4.builder import HTMLTreeBuilder
from latex2mathml.converter import convert
from nbconvert.exporters import HTMLExporter, TemplateExporter
from nbconvert.filters.highlight import Highlight2HTML
from nbconvert.filters.widgetsdatatypefilter import WidgetsDataTypeFilter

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


REMEMBERED = 20_000  # [entries] per cache: a class's distinct cells and formulas, a few MB


class _Remembered(OrderedDict):
    """A bounded cache of pure results: ``remember(key, compute)`` (the least recently used are dropped)."""

    def remember(self, key, compute):
        if key in self:
            self.move_to_end(key)
            return self[key]
        value = self[key] = compute()
        if len(self) > REMEMBERED:
            self.popitem(last=False)
        return value


_MATHML = _Remembered()
_HIGHLIGHTED = _Remembered()
_CELL_SOUP = _Remembered()


def _mathml(latex: str, display: str) -> str:
    return _MATHML.remember((latex, display), lambda: _convert_math(latex, display))


def _convert_math(latex: str, display: str) -> str:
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


# -- nbconvert's BeautifulSoup pass, one cell at a time --------------------------------------------------------

# a cell of nbconvert's classic template (nbgrader's feedback): where the page is cut
CELL_START = re.compile(r'<div (?:id="[^"<>]*" )?class="cell border-box-sizing ')
CELLS_MARK = "forcelab-cells-go-here"  # a comment where the cells were, in the page without them
# an explicit end tag of an empty element (``</img>``): BeautifulSoup drops it after an earlier ``<img>``
# anywhere on the page, so a page with one is not cut
EMPTY_END_TAG = re.compile(r"</\s*(?:" + "|".join(sorted(HTMLTreeBuilder.DEFAULT_EMPTY_ELEMENT_TAGS)) + r")\b", re.I)
MISSING_ALT = "No description has been provided for this image"


class _NestedSoup(BeautifulSoup):
    """BeautifulSoup that notes whether every end tag closed the innermost open tag and all were closed."""

    def reset(self):
        super().reset()
        self.depth, self.irregular = 0, False

    def handle_starttag(self, name, namespace, nsprefix, attrs, *args, **kwargs):
        tag = super().handle_starttag(name, namespace, nsprefix, attrs, *args, **kwargs)
        self.depth += 1
        return tag

    def handle_endtag(self, name, nsprefix=None):
        current = self.currentTag
        if self.depth == 0 or current.name != name or current.prefix != nsprefix:
            self.irregular = True
        self.depth -= 1
        super().handle_endtag(name, nsprefix)


def _alt_and_text(soup) -> tuple[str, int]:
    """nbconvert's changes to a parsed page (or part of one) and its text: (HTML, images given an alt text)."""
    missing_alt = 0
    for element in soup.select("img:not([alt])"):
        element.attrs["alt"] = MISSING_ALT
        missing_alt += 1
    for element in soup.select(".jp-Notebook div.jp-Cell-inputWrapper"):
        element.attrs["tabindex"] = "0"
    for element in soup.select(".jp-Notebook div.jp-OutputArea-output"):
        element.attrs["tabindex"] = "0"
    return str(soup), missing_alt


def _whole_page(page: str) -> tuple[str, int]:
    """nbconvert's pass (``HTMLExporter.from_notebook_node``): the page parsed and written out whole."""
    return _alt_and_text(BeautifulSoup(page, features="html.parser"))


def _cell(chunk: str) -> tuple[str, int] | None:
    """One cell's HTML as the pass leaves it, or None if it is not strictly nested (it would depend on the page)."""
    soup = _NestedSoup(chunk, features="html.parser")
    if soup.irregular or soup.depth != 0:
        return None
    return _alt_and_text(soup)


def soup_pass(page: str) -> tuple[str, int]:
    """``page`` as nbconvert's BeautifulSoup pass writes it: (HTML, images given an alt text), byte for byte.

    Each cell but the last is parsed on its own (and remembered); the rest of
    the page is parsed with a comment in place of those cells, which the
    cells' HTML then replaces. The parser builds the same tree either way when
    every cell is strictly nested and sits where no open tag changes how its
    text is kept (a ``<style>`` or ``<script>``); otherwise, or when the page
    has Lab cells (whose pass depends on the page around them), the page is
    parsed whole.
    """
    starts = [match.start() for match in CELL_START.finditer(page)]
    if len(starts) < 2 or "jp-Notebook" in page or f"<!--{CELLS_MARK}-->" in page or EMPTY_END_TAG.search(page):
        return _whole_page(page)
    cells = []
    for start, end in zip(starts, starts[1:]):
        cell = _CELL_SOUP.remember(page[start:end], lambda chunk=page[start:end]: _cell(chunk))
        if cell is None:
            return _whole_page(page)
        cells.append(cell)
    rest = BeautifulSoup(page[: starts[0]] + f"<!--{CELLS_MARK}-->" + page[starts[-1] :], features="html.parser")
    marks = rest.find_all(string=lambda text: isinstance(text, Comment) and text == CELLS_MARK)
    if len(marks) != 1 or any(parent.name in rest.builder.string_containers for parent in marks[0].parents):
        return _whole_page(page)
    text, missing_alt = _alt_and_text(rest)
    before, after = text.split(f"<!--{CELLS_MARK}-->")
    return before + "".join(html for html, _ in cells) + after, missing_alt + sum(n for _, n in cells)


class _RememberedHighlight:
    """nbconvert's ``highlight_code`` filter, each cell's result remembered (pygments is a pure function of these)."""

    def __init__(self, highlight: Highlight2HTML):
        self.highlight = highlight
        self.options = json.dumps(highlight.extra_formatter_options, sort_keys=True, default=repr)

    def __call__(self, source, language=None, metadata=None):
        key = (self.highlight.pygments_lexer, self.options, source, language)
        key += (json.dumps(metadata, sort_keys=True, default=repr),)
        return _HIGHLIGHTED.remember(key, lambda: self.highlight(source, language=language, metadata=metadata))


class OfflineMathHTMLExporter(HTMLExporter):
    """nbconvert's HTML exporter whose output needs no network for its math (and comes faster, the same).

    ``from_notebook_node`` is ``HTMLExporter.from_notebook_node`` of the pinned
    nbconvert with its BeautifulSoup pass done by :func:`soup_pass` and the
    highlighting remembered.
    """

    def from_notebook_node(self, nb, resources=None, **kw):
        page, resources = self.template_page(nb, resources, **kw)
        output, missing_alt = soup_pass(page)
        if missing_alt:
            self.log.warning("Alternative text is missing on %s image(s).", missing_alt)
        return offline_math(output), resources

    def template_page(self, nb, resources=None, **kw):
        """(the page the template renders, resources): ``HTMLExporter.from_notebook_node`` before its soup pass."""
        language_info = nb.metadata.get("language_info", {})
        lexer = language_info.get("pygments_lexer", language_info.get("name", None))
        highlight_code = self.filters.get("highlight_code", Highlight2HTML(pygments_lexer=lexer, parent=self))
        if isinstance(highlight_code, Highlight2HTML):
            highlight_code = _RememberedHighlight(highlight_code)
        resources = self._init_resources(resources)
        filter_data_type = WidgetsDataTypeFilter(notebook_metadata=self._nb_metadata, parent=self, resources=resources)
        self.register_filter("highlight_code", highlight_code)
        self.register_filter("filter_data_type", filter_data_type)
        return TemplateExporter.from_notebook_node(self, nb, resources, **kw)
