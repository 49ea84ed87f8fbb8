from qrnav_prob.perception.debounce import CommandDebouncer, DebounceConfig


def test_same_payload_within_15_s_is_not_republished():
    d = CommandDebouncer(DebounceConfig(consensus_frames=1))
    assert d.step(0.0, ["LEFT"]) == "LEFT"
    assert d.step(5.0, ["LEFT"]) is None
    assert d.step(14.9, ["LEFT"]) is None
    assert d.step(15.1, ["LEFT"]) == "LEFT"


def test_a_different_payload_is_published_at_once():
    d = CommandDebouncer(DebounceConfig(consensus_frames=1))
    assert d.step(0.0, ["LEFT"]) == "LEFT"
    assert d.step(0.1, ["RIGHT"]) == "RIGHT"
    assert d.step(0.2, ["LEFT"]) == "LEFT"


def test_consensus_frames_remove_single_frame_misreads():
    d = CommandDebouncer(DebounceConfig(consensus_frames=3))
    assert d.step(0.0, ["LEFT"]) is None and d.step(0.1, ["LEFT"]) is None
    assert d.step(0.2, ["RIGHT"]) is None  # a one-frame misread
    assert d.step(0.3, ["LEFT"]) is None and d.step(0.4, ["LEFT"]) is None
    assert d.step(0.5, ["LEFT"]) == "LEFT"


def test_nosignal_never_overwrites_a_sign_read_a_moment_ago():
    d = CommandDebouncer(DebounceConfig(consensus_frames=1, nosignal_hold_s=3.0))
    assert d.step(0.0, ["STOP"]) == "STOP"
    assert d.step(1.0, []) is None
    assert d.step(2.9, []) is None
    assert d.step(3.1, []) == "NOSIGNAL"
    assert d.step(4.0, []) is None  # NOSIGNAL is debounced like any payload


def test_garbage_is_not_a_sign():
    d = CommandDebouncer(DebounceConfig(consensus_frames=1, nosignal_hold_s=0.0))
    assert d.step(0.0, ["hello world"]) == "NOSIGNAL"
    assert d.step(0.1, ["c: straight on"]) == "c:STRAIGHTON"
