"""The reference pages under docs/reference/ are what scripts/gen_reference.py makes from the code's
tables today; ``--check`` names a stale page and exits 1."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _gen():
    spec = importlib.util.spec_from_file_location("gen_reference_under_test", ROOT / "scripts" / "gen_reference.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def test_the_committed_reference_pages_are_the_generated_ones():
    gen = _gen()
    assert gen.stale() == [], "stale reference pages: run `python3 scripts/gen_reference.py` and commit docs/reference/"


def test_check_names_a_stale_a_missing_and_an_extra_page(tmp_path, monkeypatch, capsys):
    gen = _gen()
    for name, text in gen.generate().items():
        (tmp_path / name).write_text(text, encoding="utf-8")
    monkeypatch.setattr(gen, "OUT", tmp_path)
    assert gen.main(["--check"]) == 0
    (tmp_path / "topics.md").write_text("# Topics\n\nby hand\n", encoding="utf-8")
    (tmp_path / "recording.md").unlink()
    (tmp_path / "old.md").write_text("x\n", encoding="utf-8")
    assert gen.main(["--check"]) == 1
    err = capsys.readouterr().err
    assert "docs/reference/topics.md" in err and "docs/reference/recording.md" in err and "old.md" in err
    assert "docs/reference/parameters.md" not in err
    assert gen.main([]) == 0 and gen.stale(tmp_path) == [] and not (tmp_path / "old.md").exists()


def test_every_node_parameter_option_task_field_and_topic_is_on_its_page():
    """The pages list the tables' entries (not only agree with the script): a name per row."""
    from dmp_executor.task import TASK_FIELDS
    from pi2_bringup.preflight import NODE_TABLES
    from pi2_learner.variants import LEARNER_OPTIONS
    from pi2_msgs_py.topics import ALL_TOPICS

    ref = ROOT / "docs" / "reference"
    params = (ref / "parameters.md").read_text(encoding="utf-8")
    for (_, exe), table in NODE_TABLES.items():
        section = params.split(f"\n## {exe}\n", 1)[1].split("\n## ", 1)[0]
        for name, spec in table.items():
            assert f"| `{name}` | {spec.type} |" in section, (exe, name)
    options = (ref / "learner_options.md").read_text(encoding="utf-8")
    assert all(f"| `{n}` |" in options for n in LEARNER_OPTIONS)
    fields = (ref / "task_file.md").read_text(encoding="utf-8")
    assert all(f"| `task.{f.name}` |" in fields for f in TASK_FIELDS)
    topics = (ref / "topics.md").read_text(encoding="utf-8")
    assert all(f"\n### `{t.name}`\n" in topics for t in ALL_TOPICS)
