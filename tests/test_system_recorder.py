"""The flight recorder's writer: one channel and one JSON Schema per topic."""

from gyrover.system import messages as M
from gyrover.system import recorder
from gyrover.system.recorder import _Log, read_log


def _truth(k: int) -> M.Truth:
    return M.Truth(k=k, x=0.1 * k, y=0.0, alpha=0.0, beta=1.5, gamma=0.0, alpha_dot=0.0,
                   beta_dot=0.0, gamma_dot=0.0, u1=0.0, u2=0.0)


def test_the_schema_is_built_once_per_channel_not_per_message(tmp_path, monkeypatch):
    # building a JSON Schema costs ~0.3 ms: once per message, it was most of the
    # recorder's CPU at the sensor rate (1 kHz, several topics)
    calls = []
    real = M.json_schema
    monkeypatch.setattr(recorder.M, "json_schema", lambda tp: calls.append(tp) or real(tp))
    log = _Log(str(tmp_path / "log.mcap"), 0.17)
    for k in range(200):
        log.add("sim/truth", _truth(k))
        log.add("status", M.Status(mode="balance", task="balance", controller="improved"))
    log.close()
    assert sorted(t.__name__ for t in calls) == ["Status", "Truth"]
    msgs = list(read_log(tmp_path / "log.mcap"))
    assert [m.k for tp, m, _ in msgs if tp == "sim/truth"] == list(range(200))
    assert sum(tp == "status" for tp, _, _ in msgs) == 200
    assert sum(tp == "tf" for tp, _, _ in msgs) == 200  # the pose for Foxglove, each sample


def test_a_log_reads_with_the_segments_of_its_restarted_recorders(tmp_path, capsys):
    # issue 26, defect 9: the segments a restarted recorder wrote were not joined
    from gyrover.cli import main
    from gyrover.system.recorder import log_segments, read_run_log

    for name, ks in (("log.mcap", range(0, 5)), ("log.r1.mcap", range(5, 9)),
                     ("log.r2.mcap", range(9, 12))):
        log = _Log(str(tmp_path / name), 0.17)
        for k in ks:
            log.add("sim/truth", _truth(k))
        log.flush()  # a killed recorder leaves its last flushed chunk, no summary
        if name != "log.r1.mcap":
            log.close()
    assert [p.name for p in log_segments(tmp_path / "log.mcap")] == [
        "log.mcap", "log.r1.mcap", "log.r2.mcap"]
    ks = [m.k for tp, m, _ in read_run_log(tmp_path / "log.mcap") if tp == "sim/truth"]
    assert ks == list(range(12))
    assert main(["log", "info", str(tmp_path / "log.mcap"), "--json"]) == 0
    import json

    info = json.loads(capsys.readouterr().out)
    assert info["topics"]["sim/truth"] == 12 and len(info["segments"]) == 3
