"""BroadPhase against a numpy brute force over many steps of creates, moves and destroys, and bad input."""

from __future__ import annotations

import numpy as np
import pytest

import boxwood
from conftest import in_threads


def brute_pairs(ids, boxes, category=None, mask=None) -> set[tuple[int, int]]:
    """Every pair of live proxies whose (float32) boxes overlap, touching included, filters agreeing."""
    b = np.asarray(boxes, np.float32)
    overlap = ((b[:, None, 0] <= b[None, :, 1]) & (b[None, :, 0] <= b[:, None, 1])).all(-1)
    if category is not None:
        c, m = np.asarray(category, np.uint64), np.asarray(mask, np.uint64)
        overlap &= ((c[:, None] & m[None, :]) != 0) & ((c[None, :] & m[:, None]) != 0)
    i, j = np.nonzero(np.triu(overlap, 1))
    slot = lambda x: x & 0xFFFFFFFF  # noqa: E731 - pairs are ordered by slot
    return {tuple(sorted((int(ids[a]), int(ids[b])), key=slot)) for a, b in zip(i, j)}


def as_set(pairs: np.ndarray) -> set[tuple[int, int]]:
    assert pairs.dtype == np.int64 and pairs.ndim == 2 and pairs.shape[1] == 2
    return set(map(tuple, pairs.tolist()))


def random_boxes(rng, n, extent=20.0):
    lo = rng.uniform(0, extent, (n, 3))
    return np.stack([lo, lo + rng.uniform(0.2, 2.0, (n, 3))], axis=1)


@pytest.mark.parametrize("strategy", ["enlarge_and_rebuild", "reinsert"])
def test_steps_match_brute_force(strategy):
    rng = np.random.default_rng(51)
    bp = boxwood.BroadPhase(strategy=strategy, margin=0.2)
    live: dict[int, np.ndarray] = {}  # id -> box
    previous: set[tuple[int, int]] = set()
    total_begun = 0
    for step in range(30):
        if step % 3 == 0 or len(live) < 50:  # create a batch
            boxes = random_boxes(rng, 40)
            for i, b in zip(bp.create(boxes), boxes):
                assert i not in live
                live[int(i)] = b
        ids = np.array(sorted(live), np.int64)
        moving = rng.choice(ids, size=len(ids) // 2, replace=False)
        step_by = rng.normal(0, 0.4, (len(moving), 3))
        moved = np.array([live[i] for i in moving]) + step_by[:, None, :]
        changed = bp.move(moving, moved, displacement=step_by)
        assert changed.dtype == bool and changed.shape == (len(moving),)
        for i, b in zip(moving, moved):
            live[int(i)] = b
        if step % 4 == 1:  # destroy a few
            gone = rng.choice(ids, size=10, replace=False)
            bp.destroy(gone)
            for i in gone:
                del live[int(i)]
        events = bp.update(num_threads=1 + step % 2)
        ids = np.array(sorted(live), np.int64)
        now = brute_pairs(ids, [live[i] for i in ids])
        assert as_set(bp.pairs) == now, step
        assert as_set(events.begun) == now - previous, step
        assert as_set(events.ended) == previous - now, step
        np.testing.assert_array_equal(np.sort(bp.ids), ids)
        assert len(bp) == len(live)
        np.testing.assert_array_equal(bp.boxes(ids), np.array([live[i] for i in ids], np.float32))
        total_begun += len(events.begun)
        previous = now
    assert total_begun > 100 and len(previous) > 10, "the proxies must meet"
    # Slots were reused after destroy: ids carry a generation above the slot bits.
    assert (bp.ids >> 32).max() > 0


def test_filters_and_touching_boxes():
    bp = boxwood.BroadPhase()
    # A unit cube and three touching it on a face, each two of those touching along an edge.
    boxes = [[[0, 0, 0], [1, 1, 1]], [[1, 0, 0], [2, 1, 1]], [[0, 1, 0], [1, 2, 1]], [[0, 0, 1], [1, 1, 2]]]
    category, mask = [1, 2, 4, 1], [0b111, 0b001, 0b110, 0b110]
    ids = bp.create(boxes, category=category, mask=mask)
    events = bp.update()
    expected = brute_pairs(ids, boxes, category, mask)
    assert as_set(events.begun) == as_set(bp.pairs) == expected == {(0, 1), (1, 3)}
    everything = boxwood.BroadPhase()
    everything.create(boxes, category=1)  # one number for all
    everything.update()
    assert as_set(everything.pairs) == {(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)}


def test_empty_batches_and_repr():
    bp = boxwood.BroadPhase()
    assert bp.create(np.zeros((0, 2, 3))).shape == (0,)
    assert bp.move([], np.zeros((0, 6))).shape == (0,)
    bp.destroy([])
    events = bp.update()
    assert events.begun.shape == (0, 2) and events.ended.shape == (0, 2) and bp.pairs.shape == (0, 2)
    assert len(bp) == 0 and "0 proxies" in repr(bp) and "0 begun" in repr(events)


def test_bad_input_is_a_value_error_and_changes_nothing():
    bp = boxwood.BroadPhase()
    ids = bp.create(random_boxes(np.random.default_rng(52), 3))
    bp.update()
    before = bp.boxes(ids)
    bad_calls = [
        (lambda: bp.create([[[0, 0, 0], [1, 1, 1]], [[1, 1, 1], [0, 0, 0]]]), "row 1 must be finite with its minimum"),
        (lambda: bp.create([[[np.nan, 0, 0], [1, 1, 1]]]), "row 0 must be finite"),
        (lambda: bp.create(np.zeros((2, 3))), r"boxes must have shape \(n, 2, 3\) or \(n, 6\)"),
        (lambda: bp.create(np.zeros((1, 6)), category=[1, 2]), "category must be one number or"),
        (lambda: bp.create(np.zeros((1, 6)), mask=0.5), "mask must hold integers"),
        (lambda: bp.move([ids[0], 99], np.zeros((2, 6))), "99 is not the id of a live proxy"),
        (lambda: bp.move(ids, np.zeros((2, 6))), "ids and boxes must have the same length, got 3 and 2"),
        (lambda: bp.move(ids[:1], np.zeros((1, 6)), displacement=[[np.inf, 0, 0]]), "displacement must be finite"),
        (lambda: bp.move([[0]], np.zeros((1, 6))), r"ids must have shape \(n,\)"),
        (lambda: bp.move([0.5], np.zeros((1, 6))), "ids must hold integers"),
        (lambda: bp.destroy([ids[1], ids[1]]), "given twice"),
        (lambda: bp.destroy([ids[0], -1]), "-1 is not the id of a live proxy"),
        (lambda: boxwood.BroadPhase(margin=-1), "margin must be a finite number >= 0"),
        (lambda: boxwood.BroadPhase(strategy="sweep"), "unknown strategy"),
        (lambda: bp.update(num_threads=-1), "num_threads must be"),
    ]
    for call, message in bad_calls:
        with pytest.raises(ValueError, match=message):
            call()
    assert len(bp) == 3
    np.testing.assert_array_equal(bp.boxes(ids), before)
    # A destroyed id is stale at once, and stays stale when its slot is reused.
    bp.destroy(ids[:1])
    with pytest.raises(ValueError, match="not the id of a live proxy"):
        bp.move(ids[:1], np.zeros((1, 6)))
    bp.update()
    reused = bp.create(np.zeros((1, 6)))
    assert reused[0] & 0xFFFFFFFF == ids[0] and reused[0] != ids[0]
    with pytest.raises(ValueError, match="not the id of a live proxy"):
        bp.destroy(ids[:1])


def test_python_threads_share_one_broad_phase():
    bp = boxwood.BroadPhase()
    rng = np.random.default_rng(53)

    def work(seed: int) -> list[np.ndarray]:
        r = np.random.default_rng(seed)
        created = []
        for _ in range(20):
            ids = bp.create(random_boxes(r, 20))
            bp.move(ids, random_boxes(r, 20))
            bp.update()
            created.append(ids)
        return created

    seeds = rng.integers(0, 1000, 4)
    created = [ids for batch in in_threads(lambda i: work(int(seeds[i])), len(seeds)) for ids in batch]
    ids = np.concatenate(created)
    assert len(np.unique(ids)) == len(ids) == len(bp) == 4 * 20 * 20
    bp.update()
    assert as_set(bp.pairs) == brute_pairs(np.sort(bp.ids), bp.boxes(np.sort(bp.ids)))
