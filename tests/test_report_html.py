"""The HTML of the reports (fwctl.reports.html): markdown-it-py's CommonMark plus heading ids, verdict colours,
galleries and the side-by-side layout markers."""

from __future__ import annotations

import html.parser

from fwctl.reports.html import LAYOUT_MARKERS, heading_id, markdown_to_html

MD = """# fwctl comparison

Contents: [the step](#aerosonde-altitude-step) and **bold** with `code` and 3 < 4.

<!--row-->
### Verdict matrix

| scenario | pid |
|---|---|
| altitude-step | settled |
| course-step | diverged |
<!--next-->
### aerosonde: altitude-step

- one
- two

![first](figures/a.png)
![second & more](figures/b.png)
<!--/row-->
"""


class _Tags(html.parser.HTMLParser):
    """Every start tag with its attributes, and whether every tag opened was closed in order."""

    VOID = {"img", "meta", "br", "hr"}

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.stack: list[str] = []
        self.balanced = True

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_startendtag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_endtag(self, tag):
        if not self.stack or self.stack.pop() != tag:
            self.balanced = False


def _parse(text: str) -> _Tags:
    p = _Tags()
    p.feed(text)
    p.close()
    return p


def test_heading_id_matches_the_links():
    assert heading_id("aerosonde: altitude-step") == "aerosonde-altitude-step"
    assert heading_id("robustness (x8)") == "robustness-x8"
    assert heading_id("External benchmark: fixed-wing-gym v0.1") == "external-benchmark-fixed-wing-gym-v0.1"


def test_page_structure():
    out = markdown_to_html(MD, "fwctl <comparison>", {"settled": "#b7e1b0", "diverged": "#f08080"})
    p = _parse(out)
    assert p.balanced and not p.stack, "every element is closed, in order"
    assert "<title>fwctl &lt;comparison&gt;</title>" in out
    ids = [a["id"] for t, a in p.tags if t in ("h1", "h3") and "id" in a]
    assert ids == ["fwctl-comparison", "verdict-matrix", "aerosonde-altitude-step"]
    links = [a["href"] for t, a in p.tags if t == "a" and a.get("href", "").startswith("#")]
    assert links == ["#aerosonde-altitude-step"] and {h[1:] for h in links} <= set(ids)
    cells = [a for t, a in p.tags if t == "td" and a.get("class") == "v"]
    assert [c["style"] for c in cells] == ["background:#b7e1b0", "background:#f08080"]
    assert "3 &lt; 4" in out and "<strong>bold</strong>" in out and "<code>code</code>" in out
    # the images' paragraph is a gallery of linked thumbnails, escaped
    assert '<div class="gallery"><a href="figures/a.png"><img alt="first" title="first" src="figures/a.png"></a>' in out
    assert '<a href="figures/b.png"><img alt="second &amp; more"' in out
    assert not any(t == "p" for t, _ in p.tags[p.tags.index(("div", {"class": "gallery"})) :]), "no <p> around it"
    # the markers became the row's divs, and nothing of them is left as a comment
    assert out.count('<div class="row"><div>') == 1 and "</div><div>" in out and "<!--" not in out
    assert set(LAYOUT_MARKERS) == {"<!--row-->", "<!--next-->", "<!--/row-->"}


def test_a_paragraph_with_text_and_an_image_stays_a_paragraph():
    out = markdown_to_html("see ![x](x.png) here\n", "t")
    assert '<div class="gallery">' not in out and "<p>see <img" in out
