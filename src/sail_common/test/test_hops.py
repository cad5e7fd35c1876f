"""The hop log: each node's per-frame events on the monotonic clock, read back by stamp across nodes."""

from sail_common.hops import ENV, NoHopLog, hop_log, read_hops


def test_events_of_several_nodes_read_back_by_node_event_and_stamp(tmp_path, monkeypatch):
    monkeypatch.setenv(ENV, str(tmp_path))
    sim, perception = hop_log("/sail_sim"), hop_log("/robot1/sail_perception")
    sim.mark(25_000_000, "publish")
    perception.mark(25_000_000, "complete:robot1")
    perception.mark(25_000_000, "complete:robot1")  # a repeat keeps the first
    sim.mark(50_000_000, "publish")
    sim.close()
    perception.close()
    (tmp_path / "sail_agent.hops").write_text("25000000 frame 12\n25000000 command")  # cut short by a kill
    events = read_hops(tmp_path)
    assert set(events) == {"sail_sim:publish", "sail_perception:complete:robot1", "sail_agent:frame"}
    assert list(events["sail_sim:publish"]) == [25_000_000, 50_000_000]
    published, completed = events["sail_sim:publish"][25_000_000], events["sail_perception:complete:robot1"][25_000_000]
    assert published <= completed <= events["sail_sim:publish"][50_000_000]
    assert events["sail_agent:frame"] == {25_000_000: 12}


def test_without_the_environment_nothing_is_recorded(tmp_path, monkeypatch):
    monkeypatch.delenv(ENV, raising=False)
    log = hop_log("/sail_sim")
    assert isinstance(log, NoHopLog)
    log.mark(0, "publish")
    assert list(tmp_path.iterdir()) == []
