"""`import ood_bench.policies` (and the adapter modules) must not pull in a framework or the simulator."""

import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
HEAVY = ["torch", "sapien", "mani_skill", "transformers", "tensorflow", "jax", "octo", "cv2", "PIL"]


def _imported_after(statement):
    code = f"import json, sys\n{statement}\nprint(json.dumps([m for m in {HEAVY!r} if m in sys.modules]))"
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_import_policies_is_light():
    assert _imported_after("import ood_bench.policies") == []


def test_adapter_modules_import_frameworks_lazily():
    modules = ("adapters.openvla", "adapters.octo", "adapters.rt1x", "serving.client", "serving.server", "conversions")
    assert _imported_after("; ".join(f"import ood_bench.policies.{m}" for m in modules)) == []
