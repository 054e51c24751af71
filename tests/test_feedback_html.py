"""The feedback page's BeautifulSoup pass done cell by cell writes nbconvert's page byte for byte.

:func:`grader.feedback_html.soup_pass` parses each cell of nbconvert's classic
page on its own (and remembers it); a page with a cell that is not strictly
nested HTML (a student's raw HTML in Markdown: an open ``<div>``, a comment or
``<style>`` never closed, a stray end tag) goes through BeautifulSoup whole.
Either way the page is the one nbconvert's ``HTMLExporter`` writes.
"""

from __future__ import annotations

import nbformat
import pytest
from nbconvert.exporters import HTMLExporter
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook, new_output

from grader import feedback_html
from grader.layout import COURSE_ROOT

NOTEBOOK = COURSE_ROOT / "source" / "lab07" / "03_impedance_control.ipynb"

RAW_HTML_ANSWERS = {
    "an open div": "My answer <div class='x'>never closed",
    "a stray end tag": "My answer</div></div> and more",
    "an unterminated comment": "My answer <!-- to be continued",
    "an open style": "<style>p { color: red }",
    "an open script": "<script>let x = 1;",
    "an explicit end of an empty element": "line<br></br>two <img src='a.png'></img>",
    "a cell's own opening": '<div class="cell border-box-sizing text_cell rendered">inside',
    "a misnested pair": "<b><i>bold italic</b></i>",
    "an image without alt text": "<img src='data:image/png;base64,AAAA'>",
    "entities and quotes": "a &amp; b &lt; c, \"quoted\" 'single' &nbsp; &unknown; <a href='x?a=1&b=2'>link</a>",
}


def classic_page(notebook) -> str:
    """nbconvert's classic page of ``notebook`` before its BeautifulSoup pass (as nbgrader's feedback is made)."""
    page, _ = feedback_html.OfflineMathHTMLExporter(template_name="classic").template_page(notebook)
    return page


def lab_notebook():
    notebook = nbformat.read(NOTEBOOK, as_version=4)
    notebook.cells.append(new_code_cell("x = 1", outputs=[new_output("display_data", data={"image/png": "AAAA"})]))
    return notebook


def test_a_lab_page_is_cut_into_cells_and_written_as_nbconvert_writes_it():
    page = classic_page(lab_notebook())
    feedback_html._CELL_SOUP.clear()
    assert feedback_html.soup_pass(page) == feedback_html._whole_page(page)
    assert len(feedback_html._CELL_SOUP) > 20  # the page was cut: each cell parsed on its own
    assert all(cell is not None for cell in feedback_html._CELL_SOUP.values())
    assert feedback_html.soup_pass(page) == feedback_html._whole_page(page)  # and again, from the cells remembered


@pytest.mark.parametrize("answer", sorted(RAW_HTML_ANSWERS))
def test_a_students_raw_html_gives_nbconverts_page(answer):
    notebook = lab_notebook()
    notebook.cells.insert(5, new_markdown_cell(RAW_HTML_ANSWERS[answer]))
    page = classic_page(notebook)
    assert feedback_html.soup_pass(page) == feedback_html._whole_page(page)


def test_a_page_with_one_cell_or_none_is_parsed_whole():
    for cells in ([], [new_markdown_cell("only one")]):
        page = classic_page(new_notebook(cells=cells))
        assert feedback_html.soup_pass(page) == feedback_html._whole_page(page)


def test_the_exporter_writes_the_page_of_nbconverts_html_exporter_with_math_typeset():
    class NbconvertsOwn(HTMLExporter):
        def from_notebook_node(self, nb, resources=None, **kw):
            output, resources = super().from_notebook_node(nb, resources=resources, **kw)
            return feedback_html.offline_math(output), resources

    notebook = lab_notebook()
    notebook.cells.insert(3, new_markdown_cell(RAW_HTML_ANSWERS["an open div"]))
    for current in (lab_notebook(), notebook):
        expected, _ = NbconvertsOwn(template_name="classic").from_notebook_node(current)
        for _ in range(2):  # the second time from the remembered cells and highlighting
            written, _ = feedback_html.OfflineMathHTMLExporter(template_name="classic").from_notebook_node(current)
            assert written == expected
