"""Replays of trials as MCAP files with ROS 2 schemas: Foxglove opens them, ``ros2 bag play`` plays them.

Written with the ``mcap`` and ``mcap-ros2-support`` packages (no ROS install
needed; the message definitions are below, field for field the ROS 2 ones).
Topics, on the trial's simulated clock:

- ``/clock`` (rosgraph_msgs/Clock), ``/map`` (nav_msgs/OccupancyGrid, once),
  ``/signs`` (visualization_msgs/MarkerArray, once: the map's signs);
- ``/truth`` (geometry_msgs/PoseStamped) and ``/estimate``
  (geometry_msgs/PoseWithCovarianceStamped) every scoring tick;
- ``/particles`` (geometry_msgs/PoseArray) and ``/hypotheses`` (MarkerArray:
  the heaviest (node, heading) states) every second;
- ``/sightings`` and ``/decisions`` (std_msgs/String, JSON / text): what the
  camera read, what the navigator said.

``qrnav experiment replay FILE --png OUT`` draws a replay without Foxglove.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from qrnav_prob.config import picture_path
from qrnav_prob.errors import QrnavError

PARTICLES_PER_SNAPSHOT = 300
SNAPSHOT_S = 1.0
MAP_CELL_M = 0.1
FRAME = "map"
SEPARATOR = "=" * 80

_DEFS = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec",
    "builtin_interfaces/Duration": "int32 sec\nuint32 nanosec",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "std_msgs/String": "string data",
    "std_msgs/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\nPose pose",
    "geometry_msgs/PoseWithCovariance": "Pose pose\nfloat64[36] covariance",
    "geometry_msgs/PoseWithCovarianceStamped": "std_msgs/Header header\nPoseWithCovariance pose",
    "geometry_msgs/PoseArray": "std_msgs/Header header\nPose[] poses",
    "nav_msgs/MapMetaData": ("builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\n"
                             "geometry_msgs/Pose origin"),
    "nav_msgs/OccupancyGrid": "std_msgs/Header header\nMapMetaData info\nint8[] data",
    "rosgraph_msgs/Clock": "builtin_interfaces/Time clock",
    "sensor_msgs/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data",
    "visualization_msgs/UVCoordinate": "float32 u\nfloat32 v",
    "visualization_msgs/MeshFile": "string filename\nuint8[] data",
    "visualization_msgs/Marker": (
        "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\nint32 LINE_LIST=5\n"
        "int32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\nint32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\n"
        "int32 TRIANGLE_LIST=11\nint32 ARROW_STRIP=12\nint32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n"
        "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\n"
        "geometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\n"
        "bool frame_locked\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\n"
        "sensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\n"
        "MeshFile mesh_file\nbool mesh_use_embedded_materials"),
    "visualization_msgs/MarkerArray": "Marker[] markers",
}
TOPICS = {"/clock": "rosgraph_msgs/Clock", "/map": "nav_msgs/OccupancyGrid", "/signs": "visualization_msgs/MarkerArray",
          "/truth": "geometry_msgs/PoseStamped", "/estimate": "geometry_msgs/PoseWithCovarianceStamped",
          "/particles": "geometry_msgs/PoseArray", "/hypotheses": "visualization_msgs/MarkerArray",
          "/sightings": "std_msgs/String", "/decisions": "std_msgs/String"}


def ros_type(datatype: str) -> str:
    """geometry_msgs/Pose -> geometry_msgs/msg/Pose, the name ``ros2 bag`` looks a type up by."""
    pkg, name = datatype.split("/")
    return f"{pkg}/msg/{name}"


def message_definition(datatype: str) -> str:
    """The ros2msg text mcap-ros2 registers: the type's fields, then each type it uses, once, as ROS 2 writes it."""
    seen, order = set(), []

    def visit(t: str) -> None:
        pkg = t.split("/")[0]
        for line in _DEFS[t].splitlines():
            field_type = line.split()[0].split("[")[0]
            if "=" in line.split()[-1] or field_type in _PRIMITIVES:
                continue
            full = field_type if "/" in field_type else f"{pkg}/{field_type}"
            if full not in seen:
                seen.add(full)
                order.append(full)
                visit(full)

    visit(datatype)
    return "\n".join([_DEFS[datatype]] + [f"{SEPARATOR}\nMSG: {t}\n{_DEFS[t]}" for t in order])


_PRIMITIVES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
               "int64", "uint64", "string", "wstring"}


class Recorder:
    """What a trial keeps for its replay: poses, beliefs, particles, sightings; a plain dict at the end."""

    def __init__(self):
        self.ticks: list = []
        self.particles: list = []
        self.readings: list = []
        self._next_snapshot = 0.0

    def tick(self, t: float, pose, belief, phase: str, estimator) -> None:
        self.ticks.append((round(t, 3), [float(v) for v in pose], [float(v) for v in belief.mean],
                           [float(v) for v in np.asarray(belief.covariance).ravel()], belief.node, belief.heading,
                           float(belief.probability), phase, _top_states(belief)))
        if t >= self._next_snapshot:
            self._next_snapshot = t + SNAPSHOT_S
            poses, weights = estimator.weighted_poses()
            if len(poses):
                idx = np.linspace(0, len(poses) - 1, min(PARTICLES_PER_SNAPSHOT, len(poses))).astype(int)
                order = np.argsort(-np.asarray(weights))[:PARTICLES_PER_SNAPSHOT] if len(poses) > 5000 else idx
                self.particles.append((round(t, 3), np.asarray(poses)[order, :3].round(3).tolist()))

    def sightings(self, t: float, readings) -> None:
        self.readings.append((round(t, 3), [{"payload": r.sighting.payload, "range_m": round(r.sighting.range_m, 3),
                                             "bearing_rad": round(r.sighting.bearing_rad, 4), "true_sign": int(r.sign)}
                                            for r in readings]))

    def finish(self, navigator, res) -> dict:
        return {"ticks": self.ticks, "particles": self.particles, "readings": self.readings,
                "log": [(round(t, 3), text) for t, text in navigator.log],
                "title": f"{res.map} trial {res.trial} ({res.navigator}, {res.estimator}, {res.policy}): "
                         f"{res.outcome}"}


def _top_states(belief, k: int = 3) -> list:
    order = np.argsort(-belief.distribution)[:k]
    return [(belief.state_names[i], float(belief.distribution[i])) for i in order if belief.distribution[i] > 0.01]


# -- writing -------------------------------------------------------------------------------------------
def _stamp(t: float) -> dict:
    sec = math.floor(t)
    return {"sec": int(sec), "nanosec": int(round((t - sec) * 1e9)) % 1_000_000_000}


def _pose(x: float, y: float, yaw: float) -> dict:
    return {"position": {"x": x, "y": y, "z": 0.0},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)}}


def _header(t: float) -> dict:
    return {"stamp": _stamp(t), "frame_id": FRAME}


def _occupancy(model) -> dict:
    free = model.free
    w = int(math.ceil((free.x_max - free.x_min) / MAP_CELL_M))
    h = int(math.ceil((free.y_max - free.y_min) / MAP_CELL_M))
    xs = free.x_min + (np.arange(w) + 0.5) * MAP_CELL_M
    ys = free.y_min + (np.arange(h) + 0.5) * MAP_CELL_M
    gx, gy = np.meshgrid(xs, ys)
    data = np.where(free.contains(gx.ravel(), gy.ravel()), 0, 100).astype(np.int8)
    return {"header": _header(0.0), "info": {"map_load_time": _stamp(0.0), "resolution": MAP_CELL_M, "width": w,
                                             "height": h, "origin": _pose(free.x_min, free.y_min, 0.0)},
            "data": data.tolist()}


def _marker(t: float, ns: str, i: int, kind: int, pose: dict, scale, colour, text: str = "") -> dict:
    return {"header": _header(t), "ns": ns, "id": i, "type": kind, "action": 0, "pose": pose,
            "scale": {"x": scale[0], "y": scale[1], "z": scale[2]},
            "color": {"r": colour[0], "g": colour[1], "b": colour[2], "a": colour[3]},
            "lifetime": {"sec": 0, "nanosec": 0}, "frame_locked": False, "points": [], "colors": [],
            "texture_resource": "", "texture": {"header": _header(t), "format": "", "data": []},
            "uv_coordinates": [], "text": text, "mesh_resource": "", "mesh_file": {"filename": "", "data": []},
            "mesh_use_embedded_materials": False}


def write_replay(path: Path, model, replay: dict) -> Path:
    """The replay of one trial as an MCAP file (see the module docstring for its topics)."""
    from mcap_ros2.writer import Writer  # mcap-ros2-support: only replays need it

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".mcap.tmp")
    with open(tmp, "wb") as f:
        writer = Writer(f)
        schemas = {t: writer.register_msgdef(ros_type(t), message_definition(t)) for t in set(TOPICS.values())}

        def put(topic: str, t: float, message: dict) -> None:
            ns = int(round(t * 1e9))
            writer.write_message(topic, schemas[TOPICS[topic]], message, log_time=ns, publish_time=ns)

        put("/map", 0.0, _occupancy(model))
        put("/decisions", 0.0, {"data": replay.get("title", "")})
        put("/signs", 0.0, {"markers": [_marker(0.0, "signs", i, 9, _pose(s.x, s.y, s.yaw), (0.3, 0.3, 0.3),
                                                (0.1, 0.3, 0.9, 1.0), f"{s.key} {s.payload}")
                                        for i, s in enumerate(model.signs)]})
        events = [(t, "tick", item) for item in replay["ticks"] for t in [item[0]]]
        events += [(t, "particles", poses) for t, poses in replay["particles"]]
        events += [(t, "readings", r) for t, r in replay["readings"]]
        events += [(t, "log", text) for t, text in replay["log"]]
        for t, kind, item in sorted(events, key=lambda e: e[0]):
            if kind == "tick":
                _, pose, mean, cov, node, heading, p, phase, top = item
                put("/clock", t, {"clock": _stamp(t)})
                put("/truth", t, {"header": _header(t), "pose": _pose(*pose)})
                c = np.asarray(cov).reshape(3, 3)
                full = np.zeros((6, 6))
                full[:2, :2], full[5, 5] = c[:2, :2], c[2, 2]
                full[:2, 5] = full[5, :2] = c[:2, 2]
                put("/estimate", t, {"header": _header(t), "pose": {"pose": _pose(*mean),
                                                                    "covariance": full.ravel().tolist()}})
                markers = [_marker(t, "hypotheses", i, 9, _pose(*model.nodes[name.split("/")[0]].centre, 0.0),
                                   (0.5, 0.5, 0.5), (0.9, 0.4, 0.1, 1.0), f"{name} {q:.2f}")
                           for i, (name, q) in enumerate(top)]
                put("/hypotheses", t, {"markers": markers})
            elif kind == "particles":
                put("/particles", t, {"header": _header(t), "poses": [_pose(*q) for q in item]})
            elif kind == "readings":
                put("/sightings", t, {"data": json.dumps(item)})
            else:
                put("/decisions", t, {"data": item})
        writer.finish()
    tmp.replace(path)
    return path


# -- reading -------------------------------------------------------------------------------------------
def read_replay(path: str | Path) -> dict:
    """Every message of a replay, decoded, by topic: {topic: [(log time s, message)]}, and its schemas."""
    from mcap.reader import make_reader  # mcap: only replays need it
    from mcap_ros2.decoder import DecoderFactory  # mcap-ros2-support

    out: dict = {"topics": {}, "schemas": {}}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            out["schemas"][channel.topic] = schema.name
            out["topics"].setdefault(channel.topic, []).append((message.log_time / 1e9, decoded))
    return out


def draw_replay(path: str | Path, png: str | Path) -> Path:
    """A picture of a replay: the map, the true and estimated paths, the last particles, the decisions."""
    import matplotlib  # matplotlib: a slow import only pictures need

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # matplotlib: only pictures need it

    data = read_replay(path)
    topics = data["topics"]
    grid = topics["/map"][0][1]
    info = grid.info
    raster = np.asarray(grid.data, np.int8).reshape(info.height, info.width)
    fig, ax = plt.subplots(figsize=(10, 7))
    x0, y0 = info.origin.position.x, info.origin.position.y
    ax.imshow(raster == 0, origin="lower", cmap="Greys_r", alpha=0.35, vmin=0, vmax=1,
              extent=(x0, x0 + info.width * info.resolution, y0, y0 + info.height * info.resolution))
    truth = np.array([(m.pose.position.x, m.pose.position.y) for _, m in topics.get("/truth", [])])
    est = np.array([(m.pose.pose.position.x, m.pose.pose.position.y) for _, m in topics.get("/estimate", [])])
    if len(truth):  # split where the robot was carried (a jump between ticks)
        jumps = np.nonzero(np.hypot(*np.diff(truth, axis=0).T) > 1.0)[0] + 1
        for k, piece in enumerate(np.split(truth, jumps)):
            ax.plot(piece[:, 0], piece[:, 1], "-", color="#2ca02c", lw=1.5, label="truth" if k == 0 else None)
    if len(est):
        ax.plot(est[:, 0], est[:, 1], ".", color="#1f77b4", ms=2, label="estimate")
    if topics.get("/particles"):
        last = topics["/particles"][-1][1]
        pts = np.array([(p.position.x, p.position.y) for p in last.poses])
        if len(pts):
            ax.plot(pts[:, 0], pts[:, 1], ",", color="#d62728", alpha=0.6, label="last particles")
    for m in topics.get("/signs", [(0, None)])[0][1].markers if topics.get("/signs") else []:
        ax.plot(m.pose.position.x, m.pose.position.y, "s", color="#9467bd", ms=3)
    said = [text.data for _, text in topics.get("/decisions", [])][-6:]
    ax.set_title(Path(path).name + "\n" + "\n".join(s[:110] for s in said), fontsize=7, loc="left")
    ax.set_aspect("equal")
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    png = Path(png)
    fig.savefig(png, dpi=120)
    plt.close(fig)
    return png


def run(args) -> int:
    """`qrnav experiment replay FILE --png OUT`."""
    path = Path(args.file)
    if not path.is_file():
        raise QrnavError(str(path), "no such replay file")
    try:
        data = read_replay(path)
    except Exception as exc:  # noqa: BLE001 (any reader failure is one line naming the file)
        raise QrnavError(str(path), f"not an MCAP replay ({type(exc).__name__}: {exc})") from None
    counts = {topic: len(msgs) for topic, msgs in sorted(data["topics"].items())}
    times = [t for msgs in data["topics"].values() for t, _ in msgs]
    print(f"{path}: {sum(counts.values())} messages, {min(times):.1f}-{max(times):.1f} s simulated; "
          + ", ".join(f"{k} {v}" for k, v in counts.items()))
    if args.png:
        print(f"  wrote {draw_replay(path, picture_path('--png', args.png))}")
    return 0
