"""The job worker (python -m server.worker): its exit status in exit.json and its error line."""

import json

from server.worker import main


def test_a_refused_job_records_status_2_and_says_why(tmp_path, capsys):
    out = tmp_path / "job"
    out.mkdir()
    rc = main([str(out), "rl", "--scenarios", "scenarios/rl_train", "--validation", "scenarios/test",
               "--config", json.dumps({"iterations": 2, "validation_count": 1})])
    assert rc == 2 and json.loads((out / "exit.json").read_text()) == {"rc": 2}
    assert capsys.readouterr().err == "error scenarios/test: the test set must stay unseen; validate on another set\n"
