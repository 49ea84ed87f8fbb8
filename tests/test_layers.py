"""The layering rules of the package, read from the source: imports point down only, the library never imports the
simulator, and function-local imports are kept for optional or slow dependencies, each saying which."""

import ast
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PACKAGE = REPO / "qrnav_prob"

# bottom to top; a module may import from its own layer or lower ones. Within the sensing layer, perception and
# estimation are siblings: neither imports the other (both take records and the payload grammar from below).
LAYERS = [
    {"__init__", "errors", "config", "settings", "defaults", "angles", "headings", "payload", "records", "kernels"},
    {"freespace", "mapindex", "mapmodel", "mapfile", "layout", "profiles"},
    {"perception", "estimation"},
    {"navigation"},
    {"robot"},
    {"ros", "bench", "cli", "mapcli", "plots"},
]
SIBLINGS = {"perception", "estimation"}
# what may be imported inside a function: optional dependencies (absent on some installs) and slow imports that
# only some commands need
LOCAL_OK = {"sim", "rclpy", "rcl_interfaces", "irobot_create_msgs", "nav2_msgs", "action_msgs", "tf2_ros", "cv_bridge",
            "visualization_msgs", "std_srvs", "gtsam", "scipy", "matplotlib", "filterpy", "pyzbar", "dask",
            "distributed", "mcap", "mcap_ros2", "numba", "pyarrow", "psutil", "launch", "launch_ros", "cv2",
            "qrnav_prob"}


def _unit(module: str) -> str:
    """The layer unit of a dotted module inside qrnav_prob: 'estimation', 'mapmodel', ..."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _rank(unit: str) -> int:
    for i, layer in enumerate(LAYERS):
        if unit in layer:
            return i
    raise AssertionError(f"qrnav_prob.{unit} is in no layer of this test: add it where it belongs")


def _imports(path: Path):
    """(line, imported module, inside a function, the source line) for every import in the file."""
    module = ".".join(path.relative_to(REPO).with_suffix("").parts)
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    source = path.read_text()
    lines = source.splitlines()
    tree = ast.parse(source)
    local = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            local.update(id(n) for n in ast.walk(node) if isinstance(n, ast.Import | ast.ImportFrom))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                names = [".".join(base + ([node.module] if node.module else []))]
            else:
                names = [node.module]
        else:
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "__import__":
                yield node.lineno, "__import__", True, lines[node.lineno - 1]
            continue
        for name in names:
            yield node.lineno, name, id(node) in local, lines[node.lineno - 1]


def _sources():
    return sorted(PACKAGE.rglob("*.py"))


def test_imports_point_down_and_never_reach_the_simulator():
    problems = []
    for path in _sources():
        me = _unit("qrnav_prob." + ".".join(path.relative_to(PACKAGE).with_suffix("").parts))
        for line, name, _, _ in _imports(path):
            where = f"{path.relative_to(REPO)}:{line}"
            if name.split(".")[0] == "sim":
                problems.append(f"{where}: imports the simulator ({name})")
            if not name.startswith("qrnav_prob"):
                continue
            other = _unit(name)
            if name == "qrnav_prob":
                continue
            if _rank(other) > _rank(me):
                problems.append(f"{where}: {me} (layer {_rank(me)}) imports {name} (layer {_rank(other)})")
            if me in SIBLINGS and other in SIBLINGS and other != me:
                problems.append(f"{where}: {me} imports its sibling {name}")
    assert not problems, "\n".join(problems)


def test_function_local_imports_are_for_optional_or_slow_dependencies_and_say_so():
    problems = []
    for path in _sources() + sorted((REPO / "sim").rglob("*.py")):
        for line, name, local, text in _imports(path):
            if not local:
                continue
            where = f"{path.relative_to(REPO)}:{line}"
            root = name.split(".")[0]
            if name == "__import__":
                problems.append(f"{where}: __import__ (import the module, or importlib for a plugin)")
            elif root not in LOCAL_OK or (root == "qrnav_prob" and "#" not in text):
                problems.append(f"{where}: function-local import of {name}")
            elif "#" not in text:
                problems.append(f"{where}: function-local import of {name} without a comment saying why")
    assert not problems, "\n".join(problems)


BLOCK_SIM = """
import sys, importlib.abc
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        if name.split('.')[0] == 'sim':
            raise ImportError('blocked for this test: ' + name)
sys.meta_path.insert(0, Block())
"""


def test_the_library_and_its_command_line_work_with_the_simulator_absent():
    modules = sorted({"qrnav_prob." + ".".join(p.relative_to(PACKAGE).with_suffix("").parts).removesuffix(".__init__")
                      for p in _sources() if "ros" not in p.relative_to(PACKAGE).parts[:1]})
    code = BLOCK_SIM + "".join(f"import {m}\n" for m in modules) + (
        "from qrnav_prob.cli import main\n"
        "assert main(['map', 'next', 'diem', 'A', 'NORTH', 'STRAIGHTON']) == 0\n"
        "assert not any(k.split('.')[0] == 'sim' for k in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "C NORTH" in r.stdout
