"""End to end over real DDS: the sim bridge, the camera node and the navigator node in three processes.

Rendered frames, the project's reader, PnP, the particle filter, the executor: nothing is mocked. Every
process is started with its own session and stopped by its own id; each run has its own ROS domain. The
simulated camera is the 640x480 profile (rendering 1280x720 in real time is more than a CI machine can do
beside three nodes); the camera node and the navigator are told the same profile.
"""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PoseWithCovarianceStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from qrnav_prob.headings import Heading  # noqa: E402
from qrnav_prob.mapfile import load_map  # noqa: E402
from qrnav_prob.ros.conversions import set_yaw  # noqa: E402

PUT_DOWN = [34.0, -0.95, 0.0]  # in G's hall, facing G's DOWN sign (STOP: only G's signs say it)
HARD_PUT_DOWN = [17.2, -5.2, 0.0]  # mid-way along the E-F rung, facing its wall
HARD_DEADLINE_S = 400.0
KIDNAP_AT_S = 35.0  # simulated: mid-way along the leg E -> G
DEADLINE_S = 300.0  # wall seconds; the run ends at "mission complete" (~60-120 s here)
PROFILE = "vga"


def start(args, env):
    cmd = [sys.executable, "-m", "qrnav_prob.cli", "ros", *args]
    return subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            start_new_session=True)


def stop(proc, sig=signal.SIGINT):
    if proc.poll() is None:
        os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    return proc.stdout.read() if proc.stdout else ""


def domain_env(offset: int) -> dict:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_LOCALHOST_ONLY="1",
               ROS_DOMAIN_ID=str(150 + (os.getpid() + offset) % 80), PYTHONUNBUFFERED="1")
    os.environ["ROS_DOMAIN_ID"] = env["ROS_DOMAIN_ID"]
    return env


def pose_msg(x, y, yaw):
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = "map"
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    set_yaw(msg.pose.pose.orientation, yaw)
    cov = [0.0] * 36
    cov[0] = cov[7] = 0.05**2
    cov[35] = math.radians(3.0) ** 2
    msg.pose.covariance = cov
    return msg


class Observer:
    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("qrnav_e2e_observer", context=self.context)
        self.status, self.beliefs, self.truths, self.localisation = [], [], [], []
        latched = rclpy.qos.QoSProfile(depth=20, durability=rclpy.qos.DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(String, "qrnav/status", lambda m: self.status.append((time.monotonic(), m.data)),
                                      latched)
        self.node.create_subscription(String, "qrnav/belief",
                                      lambda m: self.beliefs.append((time.monotonic(), json.loads(m.data))), 50)
        self.node.create_subscription(String, "sim/truth",
                                      lambda m: self.truths.append((time.monotonic(), json.loads(m.data))), 50)
        self.node.create_subscription(String, "qrnav/localisation",
                                      lambda m: self.localisation.append((time.monotonic(), json.loads(m.data))), 50)
        self.initialpose = self.node.create_publisher(PoseWithCovarianceStamped, "initialpose", 5)
        self.ex = SingleThreadedExecutor(context=self.context)
        self.ex.add_node(self.node)

    def said(self, text):
        return [t for t, s in self.status if text in s]

    def spin(self, seconds):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.05)

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def run_three(bridge_args, env, until, deadline, operator_pose=None):
    sim = ["--ros-args", "-p", "use_sim_time:=true"]
    procs = [start(["sim-bridge", "--ros-args", "-p", "speed:=3.0", "-p", f"camera_profile:={PROFILE}", *bridge_args],
                   env),
             start(["camera", *sim, "-p", f"camera.profile:={PROFILE}", "-p", "compressed:=true"], env),
             start(["navigator", *sim, "-p", "map:=diem", "-p", f"camera.profile:={PROFILE}", "-p",
                    "mission_start:=on_pose"], env)]
    obs = Observer()
    outputs = []
    try:
        end = time.monotonic() + deadline
        next_pose = 0.0
        while time.monotonic() < end and not until(obs):
            obs.ex.spin_once(timeout_sec=0.05)
            # the operator's start pose, until the navigator takes it (DDS discovery takes a moment)
            if operator_pose and not obs.said("operator's pose") and time.monotonic() > next_pose:
                obs.initialpose.publish(pose_msg(*operator_pose))
                next_pose = time.monotonic() + 1.0
            dead = [p for p in procs if p.poll() is not None]
            assert not dead, f"a node died: {dead[0].args[3:5]}: {dead[0].stdout.read()[-1500:]}"
        obs.spin(1.0)
    finally:
        obs.close()
        for p in procs:
            outputs.append(stop(p))
    for p, out in zip(procs, outputs, strict=True):
        assert p.returncode == 0, out[-2000:]
        assert "Traceback" not in out, out[-2000:]
    return obs


def test_kidnapped_mission_over_dds():
    env = domain_env(0)
    model = load_map("diem")
    x, y = model.approach_point("E", Heading.NORTH)
    obs = run_three(["-p", f"kidnap_at_s:={KIDNAP_AT_S}", "-p", f"put_down:={json.dumps(PUT_DOWN)}", "-p",
                     "start_node:=E", "-p", "start_heading:=NORTH"], env, lambda o: o.said("mission complete"),
                    DEADLINE_S, (x, y, model.heading_yaw(Heading.NORTH)))
    texts = [s for _, s in obs.status]
    assert obs.said("mission complete"), "\n".join(texts[-40:])
    lifted, put_down = obs.said("kidnapped")[0], obs.said("put down")[0]
    first = [s for s in obs.status if "->" in s[1]]
    assert first and first[0][0] < lifted and "E/NORTH STRAIGHTON -> G/NORTH" in first[0][1], texts
    assert obs.truths[-1][1]["node"] == "G"  # DIEM's signs route to G from everywhere
    # Facing one of G's three STOP signs, which one is not identifiable (three identical views), nor needed
    assert_the_first_act_after_the_put_down_was_right(obs, put_down)
    # a kidnap stops the robot: no motion command while lifted once the navigator has heard of it (the bridge
    # reports what it is told; its world runs on while lifted, so how many ticks the news takes depends on
    # this machine's load: the node must hear it within a second, and stop in the same callback)
    lifted_truths = [(t, d) for t, d in obs.truths if d["phase"] == "lifted"]
    assert lifted_truths and lifted - lifted_truths[0][0] < 1.0, (lifted - lifted_truths[0][0], lifted_truths[:3])
    after_news = [d for t, d in lifted_truths if t > lifted]
    assert after_news and all(d["cmd"] == [0.0, 0.0] for d in after_news[2:]), after_news[:5]


def acted_after_put_down(obs) -> bool:
    put_down = obs.said("put down")
    return bool(put_down) and any(t > put_down[0] and ("->" in s or "STOP read" in s) for t, s in obs.status)


def assert_the_first_act_after_the_put_down_was_right(obs, put_down: float) -> None:
    """The first transition after the put-down (STOP counts): the belief it was decided on named the truth.

    That belief is the one published after the sighting that decided it: the first after the put-down whose count
    of executed transitions is up (a STOP read at the node's edge goes on driving in, and what is read on the way
    must not stand in for it)."""
    texts = [s for _, s in obs.status]
    after = [t for t, s in obs.status if t > put_down and ("->" in s or "STOP read" in s)]
    assert after, texts
    before = [b["transitions"] for t, b in obs.beliefs if t <= put_down]
    acted = [b for t, b in obs.beliefs if t > put_down and "signs" in b and b["transitions"] > (before or [0])[-1]]
    assert acted, texts
    belief = acted[0]
    truth = [d for t, d in obs.truths if t < after[0]][-1]
    assert belief["node"] == truth["node"], (belief, truth)
    # a transition needs the node (its table row); a STOP needs only the sign to be sure, and may be read from afar
    # (the robot then drives to its node)
    transition = [s for t, s in obs.status if t == after[0] and "->" in s]
    assert not transition or belief["node_probability"] >= 0.97, (belief, truth)
    assert sum(p for key, p in belief["signs"].items() if key.startswith(truth["node"] + "/")) >= 0.97, belief


def assert_every_transition_was_right(obs) -> None:
    """Each transition the navigator announced ("E/NORTH RIGHT -> ...") was decided in the node the robot was in."""
    log = "\n".join(s for _, s in obs.status)
    for when, text in obs.status:
        if "->" not in text:
            continue
        node = text.split(": ", 1)[1].split("/", 1)[0]
        truth = [d for t, d in obs.truths if t <= when]
        assert truth, log
        assert truth[-1]["node"] == node, f"{text} with the robot in {truth[-1]['node']}:\n{log}"


def test_a_put_down_in_a_rung_facing_a_wall_relocalises_over_dds():
    """The hard put-down: mid-way along the E-F rung (five rungs look alike), facing its wall, no sign in view.
    The robot has to find out which rung it is in before it acts; its first act must be right."""
    env = domain_env(1)
    model = load_map("diem")
    x, y = model.approach_point("E", Heading.NORTH)
    obs = run_three(["-p", f"kidnap_at_s:={KIDNAP_AT_S}", "-p", f"put_down:={json.dumps(HARD_PUT_DOWN)}", "-p",
                     "start_node:=E", "-p", "start_heading:=NORTH"], env, acted_after_put_down, HARD_DEADLINE_S,
                    (x, y, model.heading_yaw(Heading.NORTH)))
    texts = [s for _, s in obs.status]
    assert obs.said("put down"), "\n".join(texts[-12:])
    put_down = obs.said("put down")[0]
    assert_the_first_act_after_the_put_down_was_right(obs, put_down)


def test_no_sign_is_in_view_from_the_hard_put_down():
    """The premise of the test above, from the simulated camera's own view (the whole field of view, any range)."""
    from qrnav_prob.profiles.camera import load_camera_profile
    from sim.camera import SignView

    view = SignView(load_map("diem"), load_camera_profile(PROFILE))
    for turn in (-0.4, 0.0, 0.4):  # and a little either way
        pose = [HARD_PUT_DOWN[0], HARD_PUT_DOWN[1], HARD_PUT_DOWN[2] + turn]
        assert len(view.in_view(pose, [], 50.0)[0]) == 0


def test_a_wrong_operator_pose_is_overruled_by_the_signs():
    """The robot stands in G's hall facing G's STOP sign; the operator says it is in H's (the look-alike hall).

    Target: within 60 s of simulated time after the first contradicting sign, the belief names the true node
    with p >= 0.97, and the mission ends at G's STOP with no wrong transition (before, the wrong pose was held
    at p = 1.00 for 185 s and the robot drove past the real STOP).
    """
    env = domain_env(7)
    model = load_map("diem")
    hx, hy = model.approach_point("H", Heading.NORTH)
    obs = run_three(["-p", "start_node:=G", "-p", "start_heading:=NORTH"], env,
                    lambda o: o.said("mission complete") or o.said("giving up"), DEADLINE_S,
                    (hx, hy, model.heading_yaw(Heading.NORTH)))
    texts = [s for _, s in obs.status]
    assert obs.said("mission complete"), "\n".join(texts)
    # the evidence policy may drive out of G's hall and come back through a transition; each must be right
    assert_every_transition_was_right(obs)
    contradicted = obs.said("contradicts the belief")
    assert contradicted, texts
    sure = [(t, d) for t, d in obs.localisation if t > contradicted[0] and d["node"] == "G"
            and d["node_probability"] >= 0.97]
    assert sure, obs.localisation[-5:]
    first = min(obs.truths, key=lambda td: abs(td[0] - contradicted[0]))[1]["t"]  # simulated seconds
    when = min(obs.truths, key=lambda td: abs(td[0] - sure[0][0]))[1]["t"]
    assert when - first <= 60.0, (first, when)
    assert obs.truths[-1][1]["node"] == "G"


@pytest.mark.parametrize("node, delay, sig", [
    ("navigator", 0.3, signal.SIGINT),  # while it builds its model
    ("navigator", 4.0, signal.SIGTERM),  # while it runs and publishes
    ("camera", 0.3, signal.SIGTERM), ("camera", 3.0, signal.SIGINT),
    ("sim-bridge", 0.3, signal.SIGINT), ("sim-bridge", 4.0, signal.SIGTERM),
])
def test_a_signal_at_any_moment_ends_a_node_cleanly(node, delay, sig):
    env = domain_env(13)
    args = {"navigator": ["navigator", "--ros-args", "-p", "map:=diem", "-p", "mission_start:=immediately"],
            "camera": ["camera"], "sim-bridge": ["sim-bridge", "--ros-args", "-p", "wait_for_subscribers:=false",
                                                 "-p", "speed:=10.0"]}[node]
    p = start(args, env)
    assert _running_main(p, 60), f"the {node} process never reached its main"
    time.sleep(delay)  # from the moment the program runs (a loaded machine spends seconds starting Python)
    out = stop(p, sig)
    assert p.returncode == 0, out[-2000:]
    assert "Traceback" not in out and "RCLError" not in out, out[-2000:]


def _running_main(p, seconds) -> bool:
    """Wait until process p catches SIGINT and SIGTERM (Linux: SigCgt in /proc/PID/status): the command line's
    main() installs the SIGTERM handler first thing; before that the interpreter is still starting."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and p.poll() is None:
        try:
            status = Path(f"/proc/{p.pid}/status").read_text()
        except OSError:
            return False
        caught = int(next(line.split()[1] for line in status.splitlines() if line.startswith("SigCgt:")), 16)
        if all(caught & (1 << (int(s) - 1)) for s in (signal.SIGINT, signal.SIGTERM)):
            return True
        time.sleep(0.01)
    return False


def test_a_bad_start_parameter_is_one_line_and_exit_2():
    env = domain_env(19)
    for args in (["navigator", "--ros-args", "-p", "tick_hz:=0.0"], ["navigator", "--ros-args", "-p",
                                                                      "estimator.pf.n_particles:=many"],
                 ["camera", "--ros-args", "-p", "camera.process_hz:=-3.0"],
                 ["camera", "--ros-args", "-p", "image_topic:=not a topic!"],
                 ["navigator", "--ros-args", "-p", "cmd_vel_topic:=9cmd"],
                 ["sim-bridge", "--ros-args", "-p", "start_node:=Z"], ["sim-bridge", "--ros-args", "-p",
                                                                      "start_heading:=UP"]):
        p = start(args, env)
        out = stop(p) if p.poll() is None and not _wait(p, 30) else p.stdout.read()
        assert p.returncode == 2, (args, out[-1500:])
        assert "Traceback" not in out and any(line.startswith("qrnav:") for line in out.splitlines()), out[-1500:]


def _wait(p, seconds) -> bool:
    try:
        p.wait(timeout=seconds)
        return True
    except subprocess.TimeoutExpired:
        return False
