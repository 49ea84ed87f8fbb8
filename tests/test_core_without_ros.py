"""The core must import and run with rclpy (and every ROS message package) absent."""

import subprocess
import sys

CORE = ["qrnav_prob", "qrnav_prob.mapmodel", "qrnav_prob.layout", "qrnav_prob.cli",
        "qrnav_prob.estimation", "qrnav_prob.perception", "qrnav_prob.navigation", "sim"]

BLOCK = """
import sys, importlib.abc
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path, target=None):
        root = name.split('.')[0]
        if root in ('rclpy', 'std_msgs', 'geometry_msgs', 'sensor_msgs', 'nav_msgs', 'rosidl_runtime_py'):
            raise ImportError('blocked for this test: ' + name)
sys.meta_path.insert(0, Block())
"""


def test_core_imports_with_rclpy_absent():
    code = BLOCK + "".join(f"import {m}\n" for m in CORE) + (
        "from qrnav_prob.mapfile import load_map\n"
        "m = load_map('diem')\n"
        "print(m.next_state('A', 0, 'STRAIGHTON'))\n"
        "assert not any(k.split('.')[0] == 'rclpy' for k in sys.modules)\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "'C'" in r.stdout


def test_importing_the_package_first_keeps_openblas_to_one_thread():
    """Thread pools spin on arrays this small; set before numpy loads, unless the user chose otherwise."""
    env = {k: v for k, v in __import__("os").environ.items() if k != "OPENBLAS_NUM_THREADS"}
    code = "import os, qrnav_prob, numpy; print(os.environ['OPENBLAS_NUM_THREADS'])"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode == 0 and r.stdout.strip() == "1", r.stderr
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                       env={**env, "OPENBLAS_NUM_THREADS": "3"})
    assert r.stdout.strip() == "3"
