from __future__ import annotations

import json

from pinhop.cli import main
from pinhop.sim import native


def test_info_reports_the_robot_and_the_backend(capsys):
    assert main(["info", "--json"]) == 0
    found = json.loads(capsys.readouterr().out)
    assert found["body"]["mass"] == 8.507  # Table I
    assert found["native_backend"] is native.available()
    assert (found["native_backend_reason"] is None) is native.available()
    assert main(["info"]) == 0
    assert "native backend: " in capsys.readouterr().out
