"""Reading and checking a TOML settings file: every mistake one line naming the file."""

from __future__ import annotations

import pytest

from omopso_rl.core.errors import UserError
from omopso_rl.core.tomlfile import check_names, check_table, load_toml, read_text

SCHEMA = {"seed": ((int,), "an integer"), "gamma": ((int, float), "a number")}
SCHEMA["paired"] = ((bool,), "true or false")


def test_read_text_names_a_missing_or_non_utf8_file(tmp_path):
    with pytest.raises(UserError, match="no such study file: .*absent.toml"):
        read_text(tmp_path / "absent.toml", "study file")
    (tmp_path / "folder.toml").mkdir()  # a folder is no file
    with pytest.raises(UserError, match="no such sensitivity file: .*folder.toml"):
        read_text(tmp_path / "folder.toml", "sensitivity file")
    latin = tmp_path / "latin.toml"
    latin.write_bytes(b'name = "caf\xe9"\n')
    with pytest.raises(UserError, match=r"not UTF-8 text \(byte 11\)"):
        read_text(latin, "study file")
    good = tmp_path / "good.toml"
    good.write_text('name = "café"\n', encoding="utf-8")
    assert read_text(good, "study file") == 'name = "café"\n'


def test_load_toml_refuses_invalid_toml_and_unknown_sections():
    assert load_toml("[a]\nx = 1\n", "f.toml", ("a", "b")) == {"a": {"x": 1}}
    with pytest.raises(UserError, match="f.toml is not valid TOML"):
        load_toml("[a\n", "f.toml", ("a",))
    with pytest.raises(UserError, match=r"f.toml: unknown section \[c\] \(known: a, b\)"):
        load_toml("[c]\n", "f.toml", ("a", "b"))


def test_check_table_refuses_unknown_keys_and_wrong_types_a_bool_being_no_number():
    check_table("f.toml", "run", {"seed": 3, "gamma": 0.5, "paired": True}, SCHEMA)
    check_table("f.toml", "run", {"gamma": 1}, SCHEMA)  # an integer is a number
    with pytest.raises(UserError, match=r"f.toml: \[run\] must be a table"):
        check_table("f.toml", "run", [1], SCHEMA)
    with pytest.raises(UserError, match=r"unknown key run.sed \(known: seed, gamma, paired\)"):
        check_table("f.toml", "run", {"sed": 3}, SCHEMA)
    for key, value in (("seed", True), ("seed", 1.5), ("gamma", False), ("paired", 1)):
        with pytest.raises(UserError, match=f"f.toml: run.{key} must be"):
            check_table("f.toml", "run", {key: value}, SCHEMA)


def test_check_names_wants_distinct_strings():
    assert check_names("f.toml", "study.algorithms", ["a", "b"]) == ("a", "b")
    for bad in ([], ["a", 1]):
        with pytest.raises(UserError, match="non-empty list of strings"):
            check_names("f.toml", "study.algorithms", bad)
    with pytest.raises(UserError, match="lists a name twice"):
        check_names("f.toml", "study.algorithms", ["a", "a"])
