"""Suites expand into fixed, numbered episodes exactly as the protocol describes (docs/protocol.md)."""

import json

import numpy as np
import pytest
from test_layouts import SCENE

from ood_bench.benchmark import assets, catalogue, suites
from ood_bench.benchmark.episode import COKE_CAN_ORIENTATIONS
from ood_bench.benchmark.layouts import GAP, rested_extents


def test_suite_sizes_follow_the_grids_the_textures_and_the_targets():
    textures = len(suites.robot_textures())
    for setting in suites.definitions():
        grid = len(suites.grid_positions(suites.suites_file()["suites"][setting.name]["grid"]))
        items = suites.episodes(setting.name)
        assert len(items) == grid * textures * len(setting.targets)
        for target in setting.targets:
            assert len(suites.filter_episodes(items, target=target)) == grid * textures
    for group, members in suites.groups().items():
        assert len(suites.episodes(group)) == sum(len(suites.episodes(m)) for m in members)
    # the paper's protocol: 100 episodes per coke-can orientation, 36 per target and OOD setting
    assert {len(suites.episodes(s.name)) for s in suites.definitions("I")} == {100}
    assert {suites.episodes_per_target(s.name) for s in suites.definitions("II")} == {36}
    assert catalogue.ood_targets() == ["pear", "mustard_bottle", "tomato_soup_can"]  # Table II's order


def test_grids_and_textures_are_simplers():
    xs, ys = np.linspace(-0.35, -0.12, 5), np.linspace(-0.02, 0.42, 5)
    items = suites.episodes("horizontal")
    assert [e.spec.target.xy for e in items[:25]] == [(float(x), float(y)) for x in xs for y in ys]
    assert [e.robot_texture for e in items[::25]] == ["none", "recolor_tabletop_visual_matching_1",
                                                      "recolor_tabletop_visual_matching_2", "recolor_cabinet_visual_matching_1"]
    ood = suites.filter_episodes(suites.episodes("single"), target="pear")
    assert sorted({e.spec.target.xy for e in ood}) == sorted((float(x), float(y)) for x in np.linspace(-0.35, -0.12, 3)
                                                             for y in np.linspace(-0.02, 0.42, 3))
    assert {e.spec.target.quat for e in suites.episodes("vertical")} == {COKE_CAN_ORIENTATIONS["vertical"]}


def test_ids_are_stable_and_readable():
    assert suites.episodes("horizontal")[42].id == "horizontal/042"
    assert suites.episodes("single")[0].id == "single/pear/000"
    assert suites.episodes("distractor")[-1].id == "distractor/tomato_soup_can/035"
    ids = [e.id for e in suites.episodes("all")]
    assert len(ids) == len(set(ids))
    assert suites.find_episode("distractor/pear/017").spec.distractors


def simpler_instruction_name(model_id: str) -> str:
    """SIMPLER's ``CustomSceneEnv._get_instruction_obj_name``: 'opened_coke_can' -> 'coke can'."""
    dropped = {"opened", "light", "generated", "modified", "objaverse", "bridge", "baked", "v2"}
    return " ".join(w for w in model_id.split("_") if w not in dropped and not w.endswith("cm"))


def test_prompts_follow_simplers_rule():
    prompts = {e.target: e.prompt for e in suites.episodes("all")}
    assert prompts == {"coke_can": "pick coke can", "pear": "pick pear", "mustard_bottle": "pick mustard bottle",
                       "tomato_soup_can": "pick tomato soup can"}
    assert simpler_instruction_name("green_cube_3cm") == "green cube"
    assert simpler_instruction_name("bridge_spoon_generated_modified") == "spoon"
    for entry in catalogue.catalogue().values():  # SIMPLER's rule on its model id, or on a YCB scan's id
        assert entry.prompt == simpler_instruction_name(entry.model), entry.id


def test_filters():
    items = suites.episodes("ood")
    sel = suites.filter_episodes(items, target="pear", robot_texture="none", position=4)
    assert [e.id for e in sel] == ["single/pear/004", "distractor/pear/004"]
    assert len(suites.filter_episodes(items, limit=5)) == 5
    with pytest.raises(suites.SuiteError):
        suites.filter_episodes(items, ids=["single/pear/999"])
    with pytest.raises(suites.SuiteError, match="unknown suite"):
        suites.episodes("nope")


def test_committed_layouts_meet_the_design():
    layouts = suites.load_layouts("distractor_layouts.json")["episodes"]
    assert set(layouts) == {e.id for e in suites.episodes("distractor")}
    entries = catalogue.catalogue()
    for eid, layout in layouts.items():
        ds = layout["distractors"]
        assert 3 <= len(ds) <= 5, eid
        assert any(entries[d["object_id"]].source == "simpler" for d in ds), eid
        assert not {d["object_id"] for d in ds} & set(catalogue.ood_targets())
        assert any(d["role"] == "occluder" for d in ds), eid
        assert 0.3 <= layout["target_visible_fraction"] <= 1.0, eid
        # footprints inside the table and apart (no initial interpenetration)
        episode = suites.find_episode(eid)
        target = entries[episode.target]
        circles = [(np.array(episode.spec.target.xy),
                    rested_extents(assets.object_files(target)["half_extents"], (1, 0, 0, 0))[0])]
        for d in ds:
            model = entries[d["object_id"]]
            radius = rested_extents(assets.object_files(model)["half_extents"], model.rest_quat)[0]
            (x0, x1), (y0, y1) = SCENE.region
            assert x0 + radius <= d["xy"][0] <= x1 - radius and y0 + radius <= d["xy"][1] <= y1 - radius, eid
            for xy, r in circles:
                assert np.linalg.norm(np.array(d["xy"]) - xy) >= radius + r + GAP - 1e-6, eid
            circles.append((np.array(d["xy"]), radius))


def test_layout_file_is_json_with_provenance():
    data = json.loads(suites.layouts_path("distractor_layouts.json").read_text())
    assert "seed" in data and "generate_distractor_layouts.py" in data["about"]
