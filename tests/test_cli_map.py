import subprocess
import sys
from pathlib import Path

import yaml

MAPS = Path(__file__).resolve().parent.parent / "maps"


def qrnav(*args):
    return subprocess.run([sys.executable, "-m", "qrnav_prob.cli", *args], capture_output=True, text=True,
                          timeout=120)


def test_check_both_maps():
    for name in ("diem.yaml", "grid3.yaml"):
        r = qrnav("map", "check", str(MAPS / name))
        assert r.returncode == 0, r.stderr
        assert "ok" in r.stdout


def test_builtin_name_resolves():
    r = qrnav("map", "check", "diem")
    assert r.returncode == 0 and "DIEM" in r.stdout


def test_next():
    r = qrnav("map", "next", str(MAPS / "diem.yaml"), "A", "NORTH", "STRAIGHTON")
    assert (r.returncode, r.stdout) == (0, "C NORTH\n")
    r = qrnav("map", "next", str(MAPS / "diem.yaml"), "I", "NORTH", "STRAIGHTON")
    assert (r.returncode, r.stdout) == (0, "none\n")


def test_next_bad_arguments_exit_2():
    for args in (("Q", "NORTH", "LEFT"), ("A", "UP", "LEFT"), ("A", "NORTH", "JUMP")):
        r = qrnav("map", "next", str(MAPS / "diem.yaml"), *args)
        assert r.returncode == 2, r
        assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr


def test_bad_map_exits_2_with_one_line(tmp_path):
    data = yaml.safe_load((MAPS / "diem.yaml").read_text())
    data["nodes"]["B"]["centre"] = ["x", 1]
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    for sub in ("check", "show"):
        r = qrnav("map", sub, str(bad))
        assert r.returncode == 2
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and str(bad) in lines[0] and "nodes.B.centre[0]" in lines[0]


def test_show_table_and_png(tmp_path):
    out = tmp_path / "diem.png"
    r = qrnav("map", "show", str(MAPS / "diem.yaml"), "--png", str(out))
    assert r.returncode == 0, r.stderr
    assert "C/DOWN" in r.stdout and "--NORTH--> C" in r.stdout
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000


def test_layout_prints_loadable_signs():
    r = qrnav("map", "layout", str(MAPS / "grid3.yaml"), "--stop", "A", "--ids")
    assert r.returncode == 0, r.stderr
    doc = yaml.safe_load(r.stdout)
    assert doc["stop_node"] == "A" and all(":" in s["payload"] for s in doc["signs"])


def test_a_new_maps_draft_without_signs_gets_its_layout_and_then_loads(tmp_path):
    """Drawing a map is nodes, edges and corridors first; ``map layout`` places the signs; only then is it a map."""
    draft = yaml.safe_load((MAPS / "grid3.yaml").read_text())
    del draft["signs"], draft["stop_node"]
    path = tmp_path / "draft.yaml"
    path.write_text(yaml.safe_dump(draft))
    r = qrnav("map", "check", str(path))
    assert r.returncode == 2 and "missing key 'signs'" in r.stderr
    r = qrnav("map", "layout", str(path), "--stop", "I")
    assert r.returncode == 0, r.stderr
    path.write_text(yaml.safe_dump({**draft, **yaml.safe_load(r.stdout)}))
    r = qrnav("map", "check", str(path))
    assert r.returncode == 0 and "ok" in r.stdout, r.stderr


def test_layout_refuses_a_code_size_no_map_could_hold():
    for size in ("nan", "inf", "1e300", "0.001"):
        r = qrnav("map", "layout", "diem", "--stop", "G", "--size", size)
        assert r.returncode == 2 and "--size" in r.stderr and r.stderr.count("\n") == 1, (size, r.stderr)
    r = qrnav("map", "layout", "diem", "--stop", "G", "--size", "0.25")
    assert r.returncode == 0 and yaml.safe_load(r.stdout)["signs"][0]["size_m"] == 0.25


def test_map_show_png_names_what_it_wrote_and_refuses_what_it_cannot(tmp_path):
    r = qrnav("map", "show", "diem", "--png", str(tmp_path / "pictures" / "diem"))  # no suffix, no folder yet
    assert r.returncode == 0 and r.stdout.splitlines()[-1] == f"wrote {tmp_path / 'pictures' / 'diem.png'}"
    assert (tmp_path / "pictures" / "diem.png").read_bytes()[:4] == b"\x89PNG"
    (tmp_path / "taken.png").mkdir()
    for bad in (str(tmp_path / "diem.bmpx"), str(tmp_path / "taken.png")):
        r = qrnav("map", "show", "diem", "--png", bad)
        assert r.returncode == 2 and "--png" in r.stderr and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
