"""The small selection the end-to-end run tests share, and how they read and compare its records."""

import json

SLICE = ["single/pear/004", "single/tomato_soup_can/004", "horizontal/012"]
OUTCOME = ("episode_id", "success", "grasped", "consecutive_grasp", "lifted", "n_lift_significant", "steps", "error",
           "target", "robot_texture", "obj_x", "obj_y", "prompt")


def records_of(folder):
    return [json.loads(line) for line in (folder / "records.jsonl").read_text().splitlines() if line.strip()]


def outcomes(folder):
    return sorted(tuple(r[k] for k in OUTCOME) for r in records_of(folder))


def run_cmd(results, *extra):
    return ["run", "--suite", "all", "--episodes", *SLICE, "--results-dir", results, "--quiet", *extra]
