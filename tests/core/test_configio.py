from dataclasses import dataclass, field

import pytest

from grasp_rl.core.atomic import write_bytes_atomic
from grasp_rl.core.configio import from_dict, load_toml, save_toml, to_dict
from grasp_rl.core.errors import ConfigError


@dataclass(frozen=True)
class Inner:
    rate: float = 0.5
    name: str = "a"
    levels: tuple[float, ...] = (0.0, 1.0)


@dataclass(frozen=True)
class Outer:
    count: int = 3
    flag: bool = True
    limit: float | None = None
    inner: Inner = field(default_factory=Inner)


def test_round_trip_through_toml(tmp_path):
    config = Outer(count=7, flag=False, limit=2.5, inner=Inner(rate=0.25, name="b", levels=(3.0,)))
    save_toml(config, tmp_path / "c.toml")
    assert load_toml(Outer, tmp_path / "c.toml") == config
    assert to_dict(Outer()) == {
        "count": 3,
        "flag": True,
        "inner": {"rate": 0.5, "name": "a", "levels": [0.0, 1.0]},
    }


def test_missing_keys_take_defaults_and_ints_widen_to_floats():
    assert from_dict(Outer, {"inner": {"rate": 1}}) == Outer(inner=Inner(rate=1.0))


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"cuont": 1}, "unknown key(s) cuont"),
        ({"inner": {"speed": 1}}, "inner: unknown key(s) speed"),
        ({"count": "3"}, "count: expected an integer"),
        ({"count": 2.5}, "count: expected an integer"),
        ({"flag": 1}, "flag: expected true or false"),
        ({"inner": {"rate": "fast"}}, "inner.rate: expected a number"),
        ({"inner": {"levels": 3}}, "inner.levels: expected a list"),
        ({"inner": 5}, "inner: expected a table"),
    ],
)
def test_bad_values_name_the_key(data, message):
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        from_dict(Outer, data)


def test_bad_files(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_toml(Outer, tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("count = = 3\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_toml(Outer, broken)


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path, monkeypatch):
    target = tmp_path / "f.txt"
    target.write_text("old")

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr("grasp_rl.core.atomic.os.fsync", boom)
    with pytest.raises(OSError):
        write_bytes_atomic(target, b"new")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.txt"]


@dataclass(frozen=True)
class WithTunedDefault:
    inner: Inner = field(default_factory=lambda: Inner(rate=0.9, name="tuned"))


def test_partial_nested_table_keeps_the_parent_defaults():
    # Setting one nested key must not fall back to Inner's own defaults for the others.
    assert from_dict(WithTunedDefault, {"inner": {"name": "x"}}) == WithTunedDefault(
        inner=Inner(rate=0.9, name="x")
    )


def test_atomic_write_into_an_unwritable_place_is_a_user_error(tmp_path, monkeypatch):
    from grasp_rl.core.atomic import atomic_write
    from grasp_rl.core.errors import OutputError

    with pytest.raises(OutputError, match="does not exist"):
        with atomic_write(tmp_path / "missing" / "out.bin"):
            pass

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr("grasp_rl.core.atomic.tempfile.mkstemp", refuse)
    with pytest.raises(OutputError, match="cannot write in .*Permission denied"):
        with atomic_write(tmp_path / "out.bin"):
            pass
