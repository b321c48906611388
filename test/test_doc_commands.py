"""The marker lookup of test/doc_commands.py on pages it is given (a temporary tree)."""

import doc_commands
import pytest


def test_a_marked_block_is_found_and_a_missing_or_doubled_marker_is_refused(tmp_path, monkeypatch):
    (tmp_path / "docs" / "how").mkdir(parents=True)
    (tmp_path / "README.md").write_text("Prose.\n<!-- command: one -->\n```bash\necho 1\necho 2\n```\nMore.\n")
    (tmp_path / "docs" / "how" / "p.md").write_text("<!-- command: two -->\n```\nls\n```\n")
    monkeypatch.setattr(doc_commands, "ROOT", tmp_path)
    assert doc_commands.command("one") == "echo 1\necho 2\n"
    assert doc_commands.command("two") == "ls\n"
    assert set(doc_commands.markers()) == {"one", "two"}
    with pytest.raises(KeyError, match="three"):
        doc_commands.command("three")
    (tmp_path / "docs" / "again.md").write_text("<!-- command: one -->\n```bash\nx\n```\n")
    with pytest.raises(ValueError, match="one"):
        doc_commands.markers()
