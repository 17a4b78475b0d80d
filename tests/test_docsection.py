"""brachiate.docsection: a marked section of a page is rewritten and nothing else is."""

from __future__ import annotations

import pytest

from brachiate.docsection import kept_sections, markers, write_section


def test_a_section_is_replaced_in_place_and_the_prose_around_it_kept(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# Title\n\nprose\n\n<!-- t:begin -->\nold\n<!-- t:end -->\n\nmore prose\n")
    assert write_section(page, "t", "\nnew table\n")
    assert page.read_text() == "# Title\n\nprose\n\n<!-- t:begin -->\n\nnew table\n\n<!-- t:end -->\n\nmore prose\n"
    write_section(page, "t", "\nnew table\n")  # again: the same page
    assert page.read_text().count("new table") == 1


def test_a_missing_section_is_appended_skipped_or_refused(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("prose\n")
    assert not write_section(page, "t", "x", missing="skip")
    assert page.read_text() == "prose\n"
    with pytest.raises(ValueError, match="page.md has no section 't'"):
        write_section(page, "t", "x", missing="error")
    assert write_section(page, "t", "x", heading="## T")
    assert page.read_text() == "prose\n\n## T\n\n<!-- t:begin -->\nx\n<!-- t:end -->\n"
    fresh = tmp_path / "fresh.md"
    write_section(fresh, "t", "x")
    assert fresh.read_text() == "<!-- t:begin -->\nx\n<!-- t:end -->\n"


def test_a_rewritten_page_keeps_the_sections_others_wrote():
    begin, end = markers("other")
    old = f"# Old\n\n{begin}\nkept\n{end}\n"
    assert kept_sections(old, "# New\n") == f"# New\n\n{begin}\nkept\n{end}\n"
    assert kept_sections(old, f"# New\n\n{begin}\nmine\n{end}\n") == f"# New\n\n{begin}\nmine\n{end}\n"
