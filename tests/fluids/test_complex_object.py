"""The feature set of 4.3 as a complex object of 3.1 (Element hierarchy + core CoherencyChecks).

On the features extracted from the shared drop splash: the hierarchy is coherent (every
per-frame piece under its space-time feature, one per frame of its range, every component of
every frame in exactly one feature), and broken copies are reported by the core check runner --
with the tools' own message for a set used with another sequence.
"""

from __future__ import annotations

import dataclasses
import json

import pytest

from smartshapes.cli import main
from smartshapes.core.io import describe
from smartshapes.errors import BadInput
from smartshapes.fluids import copy_feature
from smartshapes.fluids.aggregation import SpaceTimeFeature
from smartshapes.fluids.complex_object import FEATURE_CHECKS
from smartshapes.fluids.extraction import open_sequence


def _by_check(root):
    out: dict[str, list] = {}
    for v in FEATURE_CHECKS.violations(root):
        out.setdefault(v.check, []).append(v)
    return out


def test_splash_features_are_a_coherent_hierarchy(splash_features):
    fs = splash_features
    root = fs.as_complex_object()
    feats = root.of_type("feature")
    assert [e.params["feature"] for e in feats] == [f.id for f in fs.features]
    for e, f in zip(feats, fs.features):
        assert e.parent is root
        assert [(p.params["frame"], p.params["index"]) for p in e.children] == list(f.nodes)
        for p in e.children:
            assert p.type == "frame_feature" and p.parent is e and e.params["first_frame"] <= p.params["frame"] <= e.params["last_frame"]
            assert p.params["n_vertices"] == fs.frame_feature(p.params["frame"], p.params["index"]).n_vertices
    # a partition: every component of every frame is one piece of one feature
    assert len(root.of_type("frame_feature")) == sum(len(ff) for ff in fs.frame_features)
    assert FEATURE_CHECKS.violations(root) == []


def test_a_feature_with_a_gap_is_reported_by_the_core_runner(splash_features):
    fs = splash_features
    f = max(fs.features, key=len)
    t, k = f.nodes[len(f) // 2]
    gap = SpaceTimeFeature(f.id, tuple(n for n in f.nodes if n != (t, k)))
    broken = dataclasses.replace(fs, features=[gap if x.id == f.id else x for x in fs.features])
    v = _by_check(broken.as_complex_object())
    assert set(v) == {"feature.consecutive", "feature_set.partition"}
    (c,) = v["feature.consecutive"]
    assert c.element_id == f"F{f.id}" and c.magnitude == 1 and f"no frame feature at frames [{t}]" in c.detail
    (p,) = v["feature_set.partition"]
    assert p.detail == f"frame {t}: 1 frame feature(s) in no space-time feature, 0 in several, 0 not in the frame"


def test_a_component_in_two_features_and_a_range_past_the_sequence_are_reported(splash_features):
    fs = splash_features
    a = max(fs.features, key=len)
    twin = SpaceTimeFeature(len(fs.features), a.nodes)  # a second feature over the same components
    v = _by_check(dataclasses.replace(fs, features=[*fs.features, twin]).as_complex_object())
    assert set(v) == {"feature_set.partition"}
    assert [x.detail for x in v["feature_set.partition"]] == [
        f"frame {t}: 0 frame feature(s) in no space-time feature, 1 in several, 0 not in the frame" for t in a.frames
    ]
    last = fs.n_frames - 1
    tail = max(fs.features, key=lambda f: f.last_frame)
    assert tail.last_frame == last
    past = SpaceTimeFeature(tail.id, tail.nodes + ((last + 1, 0),))
    v = _by_check(dataclasses.replace(fs, features=[past if x.id == tail.id else x for x in fs.features]).as_complex_object())
    (r,) = v["feature.frame_range"]
    assert r.magnitude == 1 and r.detail == f"feature {tail.id}: frames {tail.first_frame}..{last + 1} are not a range within 0..{last}"


def test_a_set_used_with_another_sequence_gives_the_tools_message(splash_features, bumps):
    fs = splash_features
    seq = open_sequence(bumps[0])
    old = f"the feature set has {fs.n_frames} frames but {seq.source} has {len(seq)}: not the same sequence"
    with pytest.raises(BadInput) as e:
        copy_feature(seq, fs, 0)
    assert str(e.value) == old
    (v,) = _by_check(fs.as_complex_object(sequence=seq))["feature_set.same_sequence"]
    assert v.detail == old and v.magnitude == abs(fs.n_frames - len(seq))


def test_info_reports_the_hierarchy_and_violations_of_a_features_file(splash_features, tmp_path, capsys):
    fs = splash_features
    p = fs.save(tmp_path / "FEATURES.json")
    assert main(["info", "--json", str(p)]) == 0
    co = json.loads(capsys.readouterr().out)["complex_object"]
    assert co["types"] == {"feature_set": 1, "feature": len(fs.features), "frame_feature": sum(len(f) for f in fs.features)}
    assert co["coherency"]["violations"] == 0 and co["coherency"]["checks"] == len(FEATURE_CHECKS.describe())
    d = json.loads(p.read_text())
    f = max(d["features"], key=lambda f: len(f["frames"]))
    gone = f["frames"].pop(len(f["frames"]) // 2)
    p.write_text(json.dumps(d))
    co = describe(p)["complex_object"]["coherency"]
    assert co["by_check"] == {"feature.consecutive": 1, "feature_set.partition": 1}
    assert any(f"no frame feature at frames [{gone['frame']}]" in line for line in co["first"])
