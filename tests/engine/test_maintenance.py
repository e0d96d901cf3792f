"""Cache maintenance helpers: sizes, ages, listing partial entries."""
from __future__ import annotations

import pytest

from keypose_flow.engine.cache import Cache
from keypose_flow.engine.maintenance import format_size, gc, list_entries, parse_age, parse_size


@pytest.mark.parametrize("text,n", [("10G", 10 * 10**9), ("500MB", 500 * 10**6), ("1.5GiB", int(1.5 * 2**30)),
                                    ("1234", 1234), ("2 kb", 2000), ("0", 0)])
def test_parse_size(text, n):
    assert parse_size(text) == n


@pytest.mark.parametrize("text,s", [("30d", 30 * 86400), ("12h", 43200), ("45m", 2700), ("2w", 14 * 86400),
                                    ("90s", 90)])
def test_parse_age(text, s):
    assert parse_age(text) == s


@pytest.mark.parametrize("bad", ["ten", "10X", "", "-3G"])
def test_bad_sizes_say_how(bad):
    with pytest.raises(ValueError, match="e.g. 10G"):
        parse_size(bad)
    with pytest.raises(ValueError, match="e.g. 30d"):
        parse_age(bad)


def test_format_size():
    assert format_size(512) == "512 B" and format_size(2.5e6) == "2.5 MB"


def test_partial_entries_are_listed_and_old_ones_collected(tmp_path):
    import os
    import time
    cache = Cache(tmp_path)
    d = cache.entry_dir("toy/source", "ab" * 32)
    d.mkdir(parents=True)
    (d / "data.h5").write_bytes(b"x" * 10)
    infos = list_entries(cache)
    assert len(infos) == 1 and not infos[0].complete and infos[0].size == 10
    assert gc(cache, max_size=10**9)["deleted"] == []  # young partial entry: maybe being written
    old = time.time() - 7200
    os.utime(d, (old, old))
    r = gc(cache, max_size=10**9)
    assert [k for _, k, _ in r["deleted"]] == ["ab" * 32] and not d.exists()
