"""Which scenarios a run validates on: spread over families and over each family's sizes."""

from types import SimpleNamespace

from model.training.scenarios import spread


def _set(families: dict[str, int]) -> list:
    # Named as v2 sets are: index within the family first, so a sorted folder interleaves them.
    items = [SimpleNamespace(name=f"v-{i:03d}-{f}", family=f) for f, n in families.items() for i in range(n)]
    return sorted(items, key=lambda s: s.name)


def test_every_family_gets_its_turn_and_the_ends_of_its_list():
    items = _set({"aisles": 6, "halls": 6, "rooms": 6})
    picked = spread(items, 6)
    names = [s.name for s in picked]
    assert sorted(names) == names  # the folder's order is kept
    assert sorted(names) == sorted(["v-000-aisles", "v-005-aisles", "v-000-halls", "v-005-halls",
                                    "v-000-rooms", "v-005-rooms"])


def test_shares_differ_by_at_most_one_and_small_families_give_what_they_have():
    items = _set({"a": 1, "b": 10, "c": 10})
    picked = spread(items, 8)
    counts = {f: sum(s.family == f for s in picked) for f in "abc"}
    assert counts == {"a": 1, "b": 4, "c": 3} or counts == {"a": 1, "b": 3, "c": 4}
    assert len({s.name for s in picked}) == 8


def test_all_when_asked_for_more_and_no_family_is_one_group():
    items = _set({"a": 3})
    assert spread(items, 5) == items
    plain = [SimpleNamespace(name=f"s{i}", family=None) for i in range(10)]
    assert [s.name for s in spread(plain, 4)] == ["s0", "s3", "s6", "s9"]
