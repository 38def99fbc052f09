"""Mission bags are standard rosbag2 MCAP: a second, independent reader (the ``mcap`` package with
``mcap_ros2``'s decoder, which decode CDR from the message definitions embedded in the file, not
from our type store) sees the same topics, types, counts, times and decoded values as bag_reader
(``rosbags``), and metadata.yaml agrees with the file."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from collab_uav_tools.bag_reader import bag_info, read_bag

pytestmark = pytest.mark.graph

DATA = Path(__file__).resolve().parents[1] / 'data'
DATA_BAGS = sorted(p / 'bag' for p in DATA.iterdir() if (p / 'bag' / 'metadata.yaml').is_file())


@pytest.fixture(scope='module')
def fresh_mission_bag(step_x_runs):
    """A bag the mission writes now (the tests/data bags were written by an earlier version): the
    first of the session's step_x pair (tests/conftest.py), not a flight of its own."""
    return step_x_runs[0][0] / 'bag'


def mcap_file(bag: Path) -> Path:
    files = sorted(bag.glob('*.mcap'))
    assert len(files) == 1, files
    return files[0]


def same_value(ours, theirs, where: str) -> None:
    """Recursively compare a rosbags message with an mcap_ros2 one, field by field."""
    if dataclasses.is_dataclass(ours):
        for f in dataclasses.fields(ours):
            if f.name.startswith('__') or f.name.isupper():
                continue  # rosbags keeps a type's constants (e.g. DiagnosticStatus.OK) as fields
            same_value(getattr(ours, f.name), getattr(theirs, f.name), f'{where}.{f.name}')
    elif isinstance(ours, np.ndarray) or isinstance(ours, (list, tuple)):
        if isinstance(theirs, (bytes, bytearray)):
            theirs = list(theirs)
        assert len(ours) == len(theirs), where
        for i, (a, b) in enumerate(zip(ours, theirs)):
            same_value(a.item() if isinstance(a, np.generic) else a, b, f'{where}[{i}]')
    elif isinstance(ours, float) or isinstance(theirs, float):
        assert (math.isnan(ours) and math.isnan(theirs)) or ours == theirs, (where, ours, theirs)
    else:
        assert ours == theirs, (where, ours, theirs)


def check_bag(bag: Path) -> None:
    info = bag_info(bag)
    path = mcap_file(bag)
    with path.open('rb') as f:
        reader = make_reader(f)
        header = reader.get_header()
        summary = reader.get_summary()
    assert header.profile == 'ros2'
    channels = {c.topic: c for c in summary.channels.values()}
    counts = {c.topic: summary.statistics.channel_message_counts.get(c.id, 0)
              for c in summary.channels.values()}
    # topics, types, encodings, counts
    assert set(channels) == set(info.topics)
    for topic, channel in channels.items():
        schema = summary.schemas[channel.schema_id]
        assert schema.name == info.topics[topic].msgtype, topic
        assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr', topic
        assert schema.data, f'{topic}: no message definition embedded'
        assert counts[topic] == info.topics[topic].count, topic
        assert 'offered_qos_profiles' in channel.metadata, topic
    assert summary.statistics.message_count == info.message_count
    # metadata.yaml, as ros2 bag info reads it
    meta = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['storage_identifier'] == 'mcap'
    assert meta['relative_file_paths'] == [path.name]
    assert meta['message_count'] == info.message_count
    assert {t['topic_metadata']['name']: t['message_count']
            for t in meta['topics_with_message_count']} == counts
    assert {t['topic_metadata']['name']: t['topic_metadata']['type']
            for t in meta['topics_with_message_count']} == {
                t: v.msgtype for t, v in info.topics.items()}
    # every message decoded by both readers, in the same order, with the same log time
    ours = read_bag(bag)
    theirs: dict[str, list] = {}
    with path.open('rb') as f:
        # mcap_ros2's decoder builds its classes from the definitions stored in the file.
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            theirs.setdefault(channel.topic, []).append((message.log_time, decoded))
    for topic, messages in ours.items():
        other = theirs.get(topic, [])
        assert len(messages) == len(other), topic
        for k, ((t_s, msg), (log_time_ns, decoded)) in enumerate(zip(messages, other)):
            assert round(t_s * 1e9) == log_time_ns, (topic, k)
            same_value(msg, decoded, f'{topic}[{k}]')
    # and the decoded values make sense (not two readers agreeing on garbage)
    first_pose = theirs['/sim/front/pose'][0][1]
    first_reference = theirs['/front/reference'][0][1]
    assert first_pose.header.frame_id == 'map' == first_reference.header.frame_id
    assert first_reference.pose.position.z == pytest.approx(1.0)
    # the front UAV starts where the scenario's first reference is (1.75 m, or 1.25 m in vision)
    assert first_pose.pose.position.x == pytest.approx(first_reference.pose.position.x, abs=0.01)
    assert first_pose.pose.position.x in (pytest.approx(1.75, abs=0.01),
                                          pytest.approx(1.25, abs=0.01))


@pytest.mark.parametrize('bag', DATA_BAGS, ids=[b.parent.name for b in DATA_BAGS])
def test_recorded_test_bags_read_the_same_with_mcap_ros2(bag):
    check_bag(bag)


def test_a_fresh_mission_bag_reads_the_same_with_mcap_ros2(fresh_mission_bag):
    check_bag(fresh_mission_bag)
