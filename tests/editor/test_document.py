"""Document, History and commands of the editor (no browser)."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from smartshapes.core.element import Element
from smartshapes.editor.document import ChangeEvent, Command, Document, History, Snapshot
from smartshapes.errors import BadInput, EditorError


def _tree() -> Element:
    root = Element("branch", {"start": np.zeros(3), "end": np.array([0.0, 0.0, 1.0]), "radius": 0.1})
    for k in range(3):
        root.add_child(Element("branch", {"start": np.array([0.0, 0.0, 1.0]), "end": np.array([k, 1.0, 2.0]), "radius": 0.05}))
    return root


def _grow(tree: Element, k: int) -> Element:
    """A new tree: one more leaf under the first leaf, and the root radius changed."""
    new = tree.copy()
    leaf = next(iter(new.leaves()))
    leaf.add_child(Element("branch", {"start": leaf.params["end"].copy(), "end": leaf.params["end"] + k, "radius": 0.01 * k}))
    new.params["radius"] = float(new.params["radius"]) * 1.5
    return new


class AddToCounter:
    """A command given by apply/revert (no snapshots)."""

    def __init__(self, amount: int):
        self.amount = amount
        self.label = f"add {amount}"

    def apply(self, state: dict) -> dict:
        return {**state, "n": state["n"] + self.amount}

    def revert(self, state: dict) -> dict:
        return {**state, "n": state["n"] - self.amount}


def test_undo_after_n_snapshot_edits_returns_exactly_the_initial_tree():
    initial = _tree()
    doc = Document(initial.copy(), copy=Element.copy)
    for k in range(1, 8):
        doc.set_state(_grow(doc.state, k), label=f"grow {k}")
    assert not doc.state.same_as(initial)
    while doc.undo():
        pass
    assert doc.state.same_as(initial)
    assert not doc.can_undo and doc.can_redo


def test_redo_replays_every_edit_to_the_same_final_tree():
    doc = Document(_tree(), copy=Element.copy)
    states = []
    for k in range(1, 6):
        doc.set_state(_grow(doc.state, k))
        states.append(doc.state.copy())
    for _ in range(5):
        assert doc.undo()
    for expected in states:
        assert doc.redo()
        assert doc.state.same_as(expected)
    assert not doc.redo()


def test_in_place_edit_of_the_live_state_does_not_change_what_undo_restores():
    doc = Document(_tree(), copy=Element.copy)
    before = doc.state.copy()
    doc.set_state(_grow(doc.state, 1))
    doc.state.params["radius"] = -1.0  # a page mutating the live state afterwards
    doc.undo()
    assert doc.state.same_as(before)
    doc.redo()
    assert doc.state.params["radius"] == pytest.approx(0.15)


def test_snapshot_restores_copies_so_history_never_aliases_the_state():
    snap = Snapshot.of([1, [2]], [3, [4]])
    a = snap.apply(None)
    a[1].append(5)
    assert snap.apply(None) == [3, [4]]
    assert snap.revert(None) == [1, [2]]


def test_apply_revert_commands_undo_and_redo():
    doc = Document({"n": 0})
    for amount in (1, 2, 3, 4):
        doc.do(AddToCounter(amount))
    assert doc.state["n"] == 10
    assert doc.history.undo_labels == ["add 1", "add 2", "add 3", "add 4"]
    doc.undo()
    doc.undo()
    assert doc.state["n"] == 3
    assert doc.history.redo_labels == ["add 4", "add 3"]
    doc.redo()
    assert doc.state["n"] == 6


def test_a_new_edit_after_undo_clears_the_redo_stack():
    doc = Document({"n": 0})
    doc.do(AddToCounter(1))
    doc.do(AddToCounter(2))
    doc.undo()
    assert doc.can_redo
    doc.do(AddToCounter(10))
    assert not doc.can_redo
    assert not doc.redo()
    assert doc.state["n"] == 11


def test_history_keeps_at_most_max_depth_edits():
    doc = Document({"n": 0}, max_depth=3)
    for amount in range(1, 7):  # 1..6, total 21
        doc.do(AddToCounter(amount))
    undone = 0
    while doc.undo():
        undone += 1
    assert undone == 3
    assert doc.state["n"] == 21 - 6 - 5 - 4


def test_undo_with_nothing_to_undo_changes_nothing():
    calls = []
    doc = Document({"n": 5})
    doc.on_change(calls.append)
    assert not doc.undo() and not doc.redo()
    assert doc.state == {"n": 5} and calls == []


def test_listeners_hear_every_change_with_its_reason_and_label():
    events: list[ChangeEvent] = []
    doc = Document({"n": 0})
    unsubscribe = doc.on_change(events.append)
    doc.do(AddToCounter(1))
    doc.undo()
    doc.redo()
    doc.replace({"n": 7}, path="x.json")
    assert [(e.reason, e.label) for e in events] == [("do", "add 1"), ("undo", "add 1"), ("redo", "add 1"), ("replace", "x.json")]
    assert all(e.document is doc for e in events)
    unsubscribe()
    doc.do(AddToCounter(1))
    assert len(events) == 4


def test_a_failing_listener_does_not_stop_the_others_and_its_error_is_raised():
    heard = []
    doc = Document({"n": 0})

    def bad(event):
        raise RuntimeError("redraw failed")

    doc.on_change(bad)
    doc.on_change(heard.append)
    with pytest.raises(RuntimeError, match="redraw failed"):
        doc.do(AddToCounter(1))
    assert len(heard) == 1 and doc.state["n"] == 1 and doc.can_undo


def test_a_failing_command_leaves_state_and_history_unchanged():
    class Broken:
        label = "broken"

        def apply(self, state):
            raise BadInput("seed must be >= 0")

        def revert(self, state):
            return state

    doc = Document({"n": 1})
    with pytest.raises(BadInput, match="seed"):
        doc.do(Broken())
    assert doc.state == {"n": 1} and not doc.can_undo and not doc.dirty


def test_an_object_without_apply_and_revert_is_not_a_command():
    doc = Document(0)
    with pytest.raises(BadInput, match="apply"):
        doc.do(lambda s: s + 1)
    assert isinstance(AddToCounter(1), Command) and isinstance(Snapshot(1, 2), Command)


def test_dirty_follows_the_history_position_of_the_last_save(tmp_path: Path):
    doc = Document({"n": 0}, encode=lambda s: str(s["n"]).encode(), name="counter")
    assert not doc.dirty
    doc.do(AddToCounter(1))
    assert doc.dirty
    saved = doc.save(tmp_path / "c.txt")
    assert saved == tmp_path / "c.txt" and doc.path == saved
    assert saved.read_bytes() == b"1" and not doc.dirty
    doc.do(AddToCounter(1))
    assert doc.dirty
    doc.undo()
    assert not doc.dirty  # back at the saved state
    doc.undo()
    assert doc.dirty
    doc.redo()
    assert not doc.dirty


def test_undoing_past_the_depth_bound_of_a_saved_state_stays_dirty():
    doc = Document({"n": 0}, max_depth=2)
    for amount in (1, 2, 3):
        doc.do(AddToCounter(amount))
    while doc.undo():
        pass
    assert doc.state["n"] == 1  # the first edit fell off the history
    assert doc.dirty  # so this is not the opened state


def test_replace_clears_history_and_dirty_and_sets_the_path():
    doc = Document({"n": 0})
    doc.do(AddToCounter(3))
    doc.replace({"n": 9}, path="/tmp/nine.json")
    assert doc.state == {"n": 9} and not doc.dirty and not doc.can_undo and not doc.can_redo
    assert doc.path == Path("/tmp/nine.json")


def test_save_without_a_path_or_encoder_is_an_editor_error(tmp_path: Path):
    with pytest.raises(EditorError, match="enter a path"):
        Document(1, encode=lambda s: b"1", name="tree").save()
    with pytest.raises(EditorError, match="no file format"):
        Document(1, name="tree").save(tmp_path / "t.json")
    assert not (tmp_path / "t.json").exists()


def test_save_replaces_the_file_atomically_and_keeps_it_on_encoder_failure(tmp_path: Path):
    target = tmp_path / "tree.json"
    doc = Document(_tree(), encode=lambda t: t.to_json().encode(), copy=Element.copy, name="tree")
    doc.save(target)
    first = target.read_bytes()
    assert Element.from_json(first.decode()).same_as(doc.state)

    def broken(state):
        raise EditorError("cannot encode")

    doc._encode = broken
    with pytest.raises(EditorError):
        doc.save(target)
    assert target.read_bytes() == first
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tree.json"]  # no temporary left behind


def test_history_rejects_a_non_positive_depth():
    with pytest.raises(BadInput, match="max_depth"):
        History(0)


def test_concurrent_edits_from_several_threads_are_all_recorded_and_undoable():
    doc = Document({"n": 0}, max_depth=10_000)
    n_threads, per_thread = 8, 200
    barrier = threading.Barrier(n_threads)

    def worker():
        barrier.wait()
        for _ in range(per_thread):
            doc.do(AddToCounter(1))

    threads = [threading.Thread(target=worker) for _ in range(n_threads)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert doc.state["n"] == n_threads * per_thread
    assert len(doc.history) == n_threads * per_thread
    while doc.undo():
        pass
    assert doc.state["n"] == 0


def test_concurrent_snapshot_edits_never_lose_an_update():
    doc = Document([], max_depth=10_000)

    def worker(k):
        for i in range(100):
            with doc.lock:  # read-modify-write under the document lock, as pages do
                doc.set_state(doc.state + [(k, i)])

    threads = [threading.Thread(target=worker, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(doc.state) == sorted((k, i) for k in range(6) for i in range(100))


def test_a_page_save_function_writes_the_file_instead_of_the_encoder(tmp_path: Path):
    calls = []

    def save(state, path):
        calls.append((state, path))
        path.write_text(f"n={state['n']}")

    doc = Document({"n": 2}, save=save, encode=lambda s: b"never used for save", name="counter")
    doc.do(AddToCounter(1))
    target = doc.save(tmp_path / "c.cfg")
    assert calls == [({"n": 3}, target)] and target.read_text() == "n=3"
    assert not doc.dirty and doc.path == target
    doc.do(AddToCounter(1))
    doc.save()  # again to the same path
    assert target.read_text() == "n=4" and len(calls) == 2
