"""The interpreter: symbols (Eq. 3.9), emitter-specific rules (Eq. 3.10), loops (3.4.3.1), ⊕, undo/redo."""

from __future__ import annotations

import numpy as np
import pytest

from smartshapes.core.element import Element, Relation
from smartshapes.errors import BadInput
from smartshapes.grammars import (
    EditSession,
    Grammar,
    RuleCycle,
    Sculpt,
    Symbol,
    Translate,
    deform,
    get_grammar,
    interpret,
)
from smartshapes.grammars.library.tree import grammar_tree


def chain() -> Element:
    """root -> a -> b, each with a point."""
    root = Element("node", {"p": np.zeros(3)}, id="root")
    a = root.add_child(Element("node", {"p": np.ones(3)}, id="a"))
    a.add_child(Element("node", {"p": 2 * np.ones(3)}, id="b"))
    return root


def point_grammar() -> Grammar:
    g = Grammar("points")
    g.declare("node", points=("p",))

    @g.internal("node", "geometric")
    def move(elements, d):
        P = d(np.array([e.params["p"] for e in elements]))
        for e, p in zip(elements, P):
            e.params["p"] = p

    return g


def test_the_naive_ascending_rule_loops_and_the_error_names_the_rules():
    """3.4.3.1: R(e2, d) -> (e1, d) with a downward rule never terminates: RuleCycle, never a hang."""
    g = point_grammar()

    @g.rule("node", "translate", "any", name="up_always")
    def up_always(sym, ctx):
        out = ctx.up(sym)
        return out if out else ctx.down(sym.elements, sym.deformation)

    @g.rule("node", "translate", "child", name="down_again", priority=1)
    def down_again(sym, ctx):
        return ctx.down(sym.elements, sym.deformation)

    root = chain()
    with pytest.raises(RuleCycle) as exc:
        interpret(g, root, Translate([1.0, 0, 0]), element=root.find("b"))
    assert "down_again" in exc.value.rules and "up_always" in exc.value.rules
    assert "closed-loop" in str(exc.value)


def test_emitter_relations_select_the_rules_and_stop_the_loop():
    """3.4.3.3: none -> D_up, child -> D_down to the emitter's siblings, parent -> self + children, self -> internal."""
    g = point_grammar()
    seen = []

    def rule(name):
        def fn(sym, ctx):
            seen.append((name, sym.element.id, sym.relation))
            if sym.relation is Relation.NONE:
                return ctx.up(sym)
            if sym.relation is Relation.CHILD:
                others = [c for c in sym.element.children if c is not sym.emitter]
                return (
                    ctx.up(sym)
                    + ([Symbol(tuple(others), sym.deformation, (sym.element,) * len(others), Relation.PARENT)] if others else [])
                    + [Symbol((sym.emitter,), sym.deformation, (sym.element,), Relation.PARENT)]
                )
            if sym.relation is Relation.PARENT:
                return [ctx.to_self(sym.elements, sym.deformation), *ctx.down(sym.elements, sym.deformation)]
            return [ctx.internal(sym.elements, sym.deformation)]

        return fn

    for rel in ("none", "child", "parent", "self"):
        g.rule("node", "translate", rel, name=f"r_{rel}")(rule(rel))
    root = chain()
    it = interpret(g, root, Translate([1.0, 0, 0]), element=root.find("b"))
    assert [s[0] for s in seen[:3]] == ["none", "child", "child"]
    assert set(it.rules_used) == {"r_none", "r_child", "r_parent", "r_self"}
    assert root.find("b").params["p"][0] == 2.0  # nothing applied yet: rules only read


def test_no_matching_rule_says_which_type_and_kind():
    g = point_grammar()
    with pytest.raises(BadInput, match="no rule for a 'translate' deformation of a 'node'"):
        interpret(g, chain(), Translate([1.0, 0, 0]))


def test_grammar_refuses_objects_of_other_types():
    with pytest.raises(BadInput, match="does not know the element type"):
        get_grammar("house").validate(grammar_tree(seed=0, depth=1))


def test_rules_switch_on_and_off_at_run_time():
    g = get_grammar("tree")
    assert not g.is_enabled("tree.sculpt_as_radius")
    g.set_enabled("tree.sculpt_as_radius", True)
    assert g.is_enabled("tree.sculpt_as_radius")
    with pytest.raises(BadInput, match="has no rule 'tree.nope'"):
        g.set_enabled("tree.nope", True)
    tree = grammar_tree(seed=1, depth=2)
    with pytest.raises(BadInput, match="has no rule"):
        deform(g, tree, Translate([1.0, 0, 0]), rules_off=["branch.typo"])
    # every alternative off: a clear error
    b = tree.of_type("branch")[1]
    with pytest.raises(BadInput, match="switched off"):
        deform(g, tree, Translate([1.0, 0, 0]), element=b.id, rules_off=["branch.up"])


def test_independent_application_reads_the_state_before_the_edit():
    """⊕ (Eq. 3.5): a rule reading another element sees its pre-edit value, whatever the order."""
    g = point_grammar()
    reads = {}

    @g.rule("node", "translate", ("none", "parent"), name="down")
    def down(sym, ctx):
        for e in sym.elements:
            reads[e.id] = float(e.root.find("root").params["p"][0])
        return [ctx.internal(sym.elements, sym.deformation), *ctx.down(sym.elements, sym.deformation)]

    root = chain()
    deform(g, root, Translate([5.0, 0, 0]), inplace=True)
    assert reads == {"root": 0.0, "a": 0.0, "b": 0.0}
    assert root.find("b").params["p"][0] == 7.0


def test_edits_are_deterministic_and_undo_redo_is_exact():
    g = get_grammar("tree")
    tree = grammar_tree(seed=4, depth=3)
    s = EditSession(g, tree)
    b = tree.of_type("branch")[5]
    s.apply(Sculpt([0.0, 0, 3], [1.0, 0.5, 0], 2.5))
    s.apply(Translate([0.5, 0.5, 0.8]), element=b.id, persistent=True)
    s.apply(Sculpt([1.0, 0, 5], [0.0, 0.0, 1.5], 2.0), element=b.id)
    after = s.state.copy()
    assert s.replay().same_as(after)  # the records alone rebuild the state bit for bit
    assert s.undo() and s.undo() and s.undo() and not s.undo()
    assert s.state.same_as(tree)
    assert s.redo() and s.redo() and s.redo() and not s.redo()
    assert s.state.same_as(after)
    again = deform(g, tree, Sculpt([0.0, 0, 3], [1.0, 0.5, 0], 2.5)).root
    assert again.same_as(deform(g, tree, Sculpt([0.0, 0, 3], [1.0, 0.5, 0], 2.5)).root)


def test_unknown_element_id_is_a_clear_error():
    with pytest.raises(BadInput, match="no element with id 'zz'"):
        deform(get_grammar("tree"), grammar_tree(seed=0, depth=1), Translate([1.0, 0, 0]), element="zz")


def test_a_local_edit_can_tag_the_element_persistent():
    tree = grammar_tree(seed=0, depth=2)
    b = tree.of_type("branch")[2]
    out = deform(get_grammar("tree"), tree, Translate([0.2, 0, 0]), element=b.id, persistent=True)
    assert out.root.find(b.id).persistent and not b.persistent


def test_grammar_describe_lists_rules_types_and_checks():
    d = get_grammar("scene").describe()
    names = {r["name"] for r in d["rules"]}
    assert {"scene.forward", "forest.quasi_uniform", "village.merge_split", "flock.merge_on_contact", "branch.keep_attached"} <= names
    assert {"scene", "forest", "tree", "branch", "village", "house", "wall", "flock", "bird"} <= set(d["types"])
    assert any(c["name"] == "forest.coverage" for c in d["checks"])
