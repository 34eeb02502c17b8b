"""`walk --trace FILE.mcap` and `trace convert`: the MCAP trace read back with the mcap
reader and decoded as ROS 2 messages, checked against the same walk's JSON Lines trace."""

import io
import json
import sys

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from spidercal import rep103
from spidercal.kinematics import LEGS

from .. import conftest

EPOCH = 1_700_000_000  # SOURCE_DATE_EPOCH: the same stamps on every run
START = EPOCH * 1_000_000_000
TOPICS = ("/joint_states", "/tf", "/spidercal/support")


def walk(folder, trace, *more, env=None):
    return conftest.run_main("walk", "--dz", "10", "--fast", "--trace", str(trace), *more,
                             env={"SPIDERCAL_STATE": str(folder / "state.json"), "SOURCE_DATE_EPOCH": str(EPOCH),
                                  **(env or {})})


def read_mcap(path):
    """Every message by topic (schema, channel, message, decoded), the metadata by name, the header."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        messages = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            messages.setdefault(channel.topic, []).append((schema, channel, message, decoded))
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    return messages, metadata, header


@pytest.fixture(scope="module")
def walked(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mcap")
    jsonl, mcap, converted = folder / "walk.jsonl", folder / "walk.mcap", folder / "converted.mcap"
    for trace in (jsonl, mcap):
        r = walk(folder, trace)
        assert r.returncode == 0, r.stdout + r.stderr
    r = conftest.run_main("trace", "convert", str(jsonl), str(converted))
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.strip().startswith(f"{converted}: ") and r.stderr == ""
    records = [json.loads(line) for line in jsonl.read_text().splitlines()]
    return {"folder": folder, "jsonl": jsonl, "records": records, "frames": records[1:-1],
            "mcap": read_mcap(mcap), "converted": read_mcap(converted), "converted_path": converted}


def theta(frame):
    return [v for leg in LEGS for v in frame["theta"][leg]]


def check_one_joint_state_per_tick(messages, frames, rate):
    """The count, the names, the positions and the stamps of /joint_states against the frames."""
    states = messages["/joint_states"]
    assert len(states) == len(frames)
    stamps = []
    for (_, _, message, js), frame in zip(states, frames):
        assert list(js.name) == list(rep103.JOINT_NAMES)
        assert np.abs(np.array(js.position) - theta(frame)).max() <= 1e-12
        assert list(js.effort) == [] and js.header.frame_id == ""
        ns = js.header.stamp.sec * 1_000_000_000 + js.header.stamp.nanosec
        assert ns == message.log_time == message.publish_time == START + round(frame["t"] * 1e9)
        stamps.append(ns)
    steps = np.diff(stamps)
    assert (steps > 0).all() and (steps == round(1e9 / rate)).all()


def test_the_file_is_ros2_cdr(walked):
    messages, _, header = walked["mcap"]
    assert header.profile == "ros2"
    assert set(messages) == set(TOPICS)
    types = {topic: messages[topic][0][0].name for topic in TOPICS}
    assert types == {"/joint_states": "sensor_msgs/msg/JointState", "/tf": "tf2_msgs/msg/TFMessage",
                     "/spidercal/support": "spidercal_msgs/msg/Support"}
    for topic in TOPICS:
        schema, channel, _, _ = messages[topic][0]
        assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"


def test_one_joint_state_per_tick_at_the_trace_angles(walked):
    rate = walked["records"][0]["rate_hz"]
    assert walked["records"][0]["start"] == START
    check_one_joint_state_per_tick(walked["mcap"][0], walked["frames"], rate)


def test_joint_velocities_are_the_finite_differences_of_theta(walked):
    frames = walked["frames"]
    t = np.array([f["t"] for f in frames])
    th = np.array([theta(f) for f in frames])
    expected = np.gradient(th, t, axis=0, edge_order=1)  # central inside, one-sided at the ends
    got = np.array([js.velocity for _, _, _, js in walked["mcap"][0]["/joint_states"]])
    assert got.shape == th.shape and np.abs(got - expected).max() < 1e-9
    assert np.abs(got).max() > 0.5  # the legs do move


def test_tf_is_the_body_pose_of_every_tick(walked):
    tfs = walked["mcap"][0]["/tf"]
    frames = walked["frames"]
    assert len(tfs) == len(frames)
    for (_, _, message, tf), frame in zip(tfs, frames):
        (transform,) = tf.transforms
        assert transform.header.frame_id == rep103.WORLD and transform.child_frame_id == rep103.BASE_LINK
        assert transform.header.stamp.sec * 1_000_000_000 + transform.header.stamp.nanosec == message.log_time
        b = frame["body"]
        translation, rotation = rep103.body_pose(b["x"], b["z"], b["yaw"], b["height"])
        tr, ro = transform.transform.translation, transform.transform.rotation
        assert (tr.x, tr.y, tr.z) == pytest.approx(translation, abs=1e-12)
        assert (ro.x, ro.y, ro.z, ro.w) == pytest.approx(rotation, abs=1e-12)
    last = tfs[-1][3].transforms[0].transform.translation
    assert last.x == pytest.approx(0.10, abs=1e-9)  # 10 cm forward is ROS x


def test_support_channel_carries_the_margins(walked):
    support = walked["mcap"][0]["/spidercal/support"]
    frames = walked["frames"]
    assert len(support) == len(frames)
    for (_, _, _, s), frame in zip(support, frames):
        assert s.t == frame["t"] and s.phase == frame["phase"] and list(s.stance) == frame["stance"]
        assert s.margin == frame["margin"] and s.zmp_margin == frame["zmp_margin"]
        assert list(s.com) == frame["com"] and list(s.zmp) == frame["zmp"]
    assert min(s.margin for *_, s in support if len(s.stance) == 3) == walked["records"][-1]["min_margin"]


def test_header_and_summary_are_metadata(walked):
    _, metadata, _ = walked["mcap"]
    header, summary = walked["records"][0], walked["records"][-1]
    meta = metadata["spidercal"]
    assert meta["profile"] == header["profile"] == "komaromi-2022" and meta["gait"] == "crawl"
    assert {k: float(meta[k]) for k in ("dx", "dz", "phi")} == header["command"] == {"dx": 0.0, "dz": 10.0, "phi": 0.0}
    assert float(meta["rate_hz"]) == header["rate_hz"] and int(meta["start"]) == START
    assert meta["mode"] == header["mode"] == "walk" and "engine" not in meta  # (a converted drive trace keeps its mode)
    done = metadata["spidercal.summary"]
    assert int(done["steps"]) == summary["steps"] and int(done["ticks"]) == len(walked["frames"])
    assert float(done["min_margin"]) == summary["min_margin"]


def test_convert_gives_the_same_messages_as_the_direct_write(walked):
    direct, converted = walked["mcap"][0], walked["converted"][0]
    assert set(direct) == set(converted)
    for topic in TOPICS:
        a = [(m.log_time, m.sequence, m.data) for _, _, m, _ in direct[topic]]
        b = [(m.log_time, m.sequence, m.data) for _, _, m, _ in converted[topic]]
        assert a == b, topic
    assert walked["mcap"][1] == walked["converted"][1]


def test_the_count_check_bites_on_a_dropped_tick(walked, tmp_path):
    # a writer that loses a tick fails the count: convert a trace with one frame taken out
    lines = walked["jsonl"].read_text().splitlines()
    short = tmp_path / "short.jsonl"
    short.write_text("\n".join(lines[:40] + lines[41:]) + "\n")
    out = tmp_path / "short.mcap"
    r = conftest.run_main("trace", "convert", str(short), str(out))
    assert r.returncode == 0, r.stderr
    messages = read_mcap(out)[0]
    assert len(messages["/joint_states"]) == len(walked["frames"]) - 1
    with pytest.raises(AssertionError):
        check_one_joint_state_per_tick(messages, walked["frames"], walked["records"][0]["rate_hz"])


def _garble(lines, how):
    header, frame = json.loads(lines[0]), json.loads(lines[1])
    if how == "cut mid-line":
        return "\n".join(lines[:5]) + "\n" + lines[5][: len(lines[5]) // 2]
    if how == "no summary":
        return "\n".join(lines[:-1]) + "\n"
    if how == "no header":
        return "\n".join(lines[1:]) + "\n"
    if how == "empty":
        return ""
    if how == "not JSON in the middle":
        return "\n".join(lines[:3] + ["{\"type\": \"frame\", oops"] + lines[3:]) + "\n"
    if how == "theta of two numbers":
        frame["theta"]["RB"] = [0.1, 0.2]
    elif how == "no theta":
        del frame["theta"]
    elif how == "t going back":
        frame["t"] = -1.0
        return "\n".join([lines[0], lines[1], json.dumps(frame)] + lines[2:]) + "\n"
    elif how == "a header without rate_hz":
        del header["rate_hz"]
        return "\n".join([json.dumps(header)] + lines[1:]) + "\n"
    elif how == "a stance of unknown legs":
        frame["stance"] = ["RF", "XX"]
    elif how == "a line after the summary":
        return "\n".join(lines + [lines[1]]) + "\n"
    return "\n".join([lines[0], json.dumps(frame)] + lines[2:]) + "\n"


GARBLED = {
    "cut mid-line": (6, "not JSON"), "no summary": (None, "ends without its summary"),
    "no header": (1, "starts with its header"), "empty": (None, "empty"),
    "not JSON in the middle": (4, "not JSON"), "theta of two numbers": (2, "theta.RB is not three numbers"),
    "no theta": (2, "has no theta"), "t going back": (3, "does not come after"),
    "a header without rate_hz": (1, "has no rate_hz"), "a stance of unknown legs": (2, "stance is not a list of legs"),
    "a line after the summary": (None, "after the summary"),
}


@pytest.mark.parametrize("how", list(GARBLED))
def test_a_bad_trace_is_refused_with_one_line(walked, tmp_path, how):
    lines = walked["jsonl"].read_text().splitlines()
    bad = tmp_path / "bad.jsonl"
    bad.write_text(_garble(lines, how))
    out = tmp_path / "out.mcap"
    r = conftest.run_main("trace", "convert", str(bad), str(out))
    line, words = GARBLED[how]
    assert r.returncode == 2 and r.stdout == ""
    assert len(r.stderr.splitlines()) == 1 and r.stderr.startswith(f"spidercal: error: {bad}"), r.stderr
    if line is not None:
        assert r.stderr.startswith(f"spidercal: error: {bad}:{line}: "), r.stderr
    assert words in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()


@pytest.mark.parametrize("case", ["an MCAP file", "not UTF-8", "missing", "a folder"])
def test_convert_refuses_what_is_not_a_trace(walked, tmp_path, case):
    source = {"an MCAP file": walked["converted_path"], "missing": tmp_path / "nothing.jsonl", "a folder": tmp_path,
              "not UTF-8": tmp_path / "latin1.jsonl"}[case]
    if case == "not UTF-8":
        source.write_bytes(b'{"type": "header", "profile": "caf\xe9"}\n')
    r = conftest.run_main("trace", "convert", str(source), str(tmp_path / "out.mcap"))
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1 and r.stderr.startswith(f"spidercal: error: {source}")


def test_convert_writes_only_mcap_into_a_folder_that_exists(walked, tmp_path):
    r = conftest.run_main("trace", "convert", str(walked["jsonl"]), str(tmp_path / "out.jsonl"))
    assert r.returncode == 2 and "give a file name ending in .mcap" in r.stderr
    r = conftest.run_main("trace", "convert", str(walked["jsonl"]), str(tmp_path / "missing" / "out.mcap"))
    assert r.returncode == 2 and "does not exist" in r.stderr and len(r.stderr.splitlines()) == 1


@pytest.mark.parametrize("command", ["walk", "convert"])
def test_without_the_mcap_packages_one_line_says_what_to_install(walked, tmp_path, monkeypatch, command):
    for name in ("mcap", "mcap.writer", "mcap_ros2", "mcap_ros2.writer"):
        monkeypatch.setitem(sys.modules, name, None)  # import fails as if not installed
    out = tmp_path / "walk.mcap"
    if command == "walk":
        r = walk(tmp_path, out)
    else:
        r = conftest.run_main("trace", "convert", str(walked["jsonl"]), str(out))
    assert r.returncode == 2, r.stdout + r.stderr
    assert r.stderr.splitlines() == [r.stderr.strip()] and "pip install 'spidercal[ros]'" in r.stderr
    assert "plan:" not in r.stdout  # checked before planning
    assert not out.exists()


def test_a_jsonl_suffix_or_any_other_stays_json_lines(walked, tmp_path):
    trace = tmp_path / "walk.trace"
    r = walk(tmp_path, trace)
    assert r.returncode == 0, r.stderr
    assert [json.loads(line) for line in trace.read_text().splitlines()] == walked["records"]


def test_without_source_date_epoch_the_trace_starts_now(tmp_path):
    import time

    before = time.time_ns()
    r = conftest.run_main("walk", "--dz", "2", "--fast", "--trace", str(tmp_path / "w.mcap"),
                          env={"SPIDERCAL_STATE": str(tmp_path / "state.json")})
    after = time.time_ns()
    assert r.returncode == 0, r.stderr
    first = read_mcap(tmp_path / "w.mcap")[0]["/joint_states"][0][2].log_time
    assert before <= first <= after


def test_a_bad_source_date_epoch_is_refused(tmp_path):
    r = walk(tmp_path, tmp_path / "w.mcap", env={"SOURCE_DATE_EPOCH": "yesterday"})
    assert r.returncode == 2 and "SOURCE_DATE_EPOCH" in r.stderr and len(r.stderr.splitlines()) == 1
    assert not (tmp_path / "w.mcap").exists()


def test_mcap_bytes_of_a_walk_without_ticks_is_a_file_with_metadata_only():
    from spidercal.gait.mcap_trace import mcap_bytes

    records = [{"type": "header", "profile": "p", "rate_hz": 50.0, "command": {"dx": 0.0, "dz": 0.0, "phi": 0.0},
                "gait": "crawl", "start": START},
               {"type": "summary", "steps": 0, "body": {"x": 0.0, "z": 0.0, "yaw": 0.0}, "min_margin": None}]
    reader = make_reader(io.BytesIO(mcap_bytes(records)), decoder_factories=[DecoderFactory()])
    assert list(reader.iter_decoded_messages()) == []
    assert {m.name for m in reader.iter_metadata()} == {"spidercal", "spidercal.summary"}
