"""The real-browser test harness itself: Chromium through Playwright renders a local page."""

from __future__ import annotations


def test_chromium_renders_a_local_page(page, tmp_path):
    html = tmp_path / "p.html"
    html.write_text("<!DOCTYPE html><title>t</title><p id='x'>hello</p><script>document.getElementById('x')"
                    ".textContent += ' world'</script>", encoding="utf-8")
    page.goto(html.as_uri())
    assert page.text_content("#x") == "hello world"  # scripts ran
    page.screenshot(path=str(tmp_path / "smoke.png"))
    assert (tmp_path / "smoke.png").stat().st_size > 0
    assert page.errors == []
