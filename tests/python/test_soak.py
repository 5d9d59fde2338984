"""Two minutes of a cell's steady load on the node (tests/python/soak.py: 1 kHz joint states, 10 Hz 640x480
clouds, a slow subscriber, a ~/save_map every 10 s): its memory stops growing after the warm-up, every joint state
is answered or counted, no save fails and nothing is logged as an error. The hour-long run is bench/soak.py's
(BENCHMARKS.md)."""
import soak

SECONDS = 120
WARM_UP = 40  # s: the map has taken the scan's cells, the allocator its working set
# RSS may grow after the warm-up by at most this. The node's working set: the map and its snapshots (a few MB each
# for this scene), two clouds in DDS's history and one being decoded (5 MB each), a save's bytes. Steady state
# must not grow by more than a map and a cloud more.
GROWTH_BOUND_KIB = 32 * 1024


def test_two_minutes_of_load_leave_memory_flat_every_joint_state_answered_and_no_error(odt_bin, tmp_path, pcl_scan):
    report = soak.run(odt_bin, tmp_path, pcl_scan, SECONDS)
    for row in report.per_minute():
        print("minute %d: %d answers, latency p50 %.3f ms p99 %.3f ms, RSS %.1f MiB" % row)
    print("counters:", report.counters)

    after_warm_up = [kib for t, kib in report.rss_kib if t >= WARM_UP]
    assert len(after_warm_up) > 60
    growth = max(after_warm_up) - after_warm_up[0]
    assert growth <= GROWTH_BOUND_KIB, f"RSS grew {growth} KiB after the warm-up: {report.rss_kib}"

    c = {k: int(v) for k, v in report.counters.items() if v.isdigit()}
    # Every joint state sent reached the node or is counted lost; every one received was answered or counted
    # skipped (none dropped: they are all good).
    assert c["joint_states_received"] + c["joint_states_lost"] == report.joints_sent
    assert c["joint_states_dropped"] == 0
    assert report.answered_stamps + c["joint_states_skipped"] == c["joint_states_received"]
    assert c["distances_not_sent"] == 0
    # The load was real: most joint states and some clouds went through, every save succeeded.
    assert report.joints_sent > 0.8 * 1000 * SECONDS
    assert c["clouds_integrated"] >= SECONDS // 10
    assert len(report.saves) >= SECONDS // 10 - 1 and all(ok for _, ok, _ in report.saves), report.saves
    assert report.slow_taken > 0
    errors = [line for line in report.log.splitlines() if line.startswith(("[ERROR]", "[FATAL]"))]
    assert not errors, "\n".join(errors[:20])
