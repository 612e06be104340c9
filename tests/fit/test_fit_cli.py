"""``b2gs fit-model`` end to end on the flight computer's logs: the parameter file the planner
takes, the JSON, the figure; bad logs and a fit that does not converge end in one line and
write nothing."""

from __future__ import annotations

import functools
import json
from collections.abc import Callable
from pathlib import Path

import pytest

from groundstation.cli.main import main
from groundstation.fit import estimator
from groundstation.planning.longitudinal import SCALES
from groundstation.planning.params import load_params
from protocols import flightlog as fl
from tests.fit.flights import TRUE, Logged

pytestmark = pytest.mark.slow


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_fit_model_writes_a_parameter_file_the_planner_reads(
    changed_logs: list[Logged], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out, fig = tmp_path / "fitted.toml", tmp_path / "fit.png"
    logs = [str(lg.path) for lg in changed_logs]
    code, stdout, _ = _run(capsys, "fit-model", *logs, "--out", str(out), "--plot", str(fig),
                           "--json", "--quiet")  # fmt: skip
    assert code == 0
    result = json.loads(stdout)
    params = load_params(out)  # what b2gs plan launch --params reads
    for name in SCALES:
        fitted = result["parameters"][name]
        assert getattr(params.aero, name) == pytest.approx(fitted["value"], abs=1e-6)
        assert abs(fitted["value"] - TRUE[name]) <= 3 * fitted["se"]
    assert [f["name"] for f in result["flights"]] == logs
    assert result["unidentified"] == {} and result["residual_variance_factor"] < 1.3
    header = out.read_text().split("\n[", 1)[0]  # the header says how well, in comments
    se = result["parameters"]["thrust_scale"]["se"]
    assert f"# aero.thrust_scale = {params.aero.thrust_scale:.6f} +- {se:.6f}" in header
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and result["plot"] == str(fig)
    # an existing output is refused without --force, before any work
    code, _, err = _run(capsys, "fit-model", *logs, "--out", str(out), "--quiet")
    assert code == 1 and "pass --force" in err


def _records(data: bytes) -> tuple[bytes, list[bytes]]:
    h = fl.decode_header(data)
    body = data[h.header_size :]
    return data[: h.header_size], [body[i : i + 100] for i in range(0, len(body), 100)]


def _other_vehicle(data: bytes) -> bytes:
    h = fl.decode_header(data)
    head = fl.encode_header(
        flight=h.flight, flights_dropped=h.flights_dropped, start_us=h.start_us,
        firmware=h.firmware, sw_version=h.sw_version, sysid=h.sysid, compid=h.compid,
        ref_identity=h.ref_identity, ref_samples=h.ref_samples, ref_period_us=h.ref_period_us,
        params=h.params, vehicle="X7",
    )  # fmt: skip
    return head + data[h.header_size :]


def _no_launch(data: bytes) -> bytes:
    head, recs = _records(data)
    return head + b"".join(recs[:20])  # the hold: ARMED only


def _cut(data: bytes) -> bytes:
    head, recs = _records(data)
    return head + b"".join(recs[:80]) + recs[80][:37]


def _gap(data: bytes) -> bytes:
    head, recs = _records(data)
    return head + b"".join(recs[:70] + recs[73:])


def _corrupt(data: bytes) -> bytes:
    head, recs = _records(data)
    bad = bytearray(recs[90])
    bad[10] ^= 0x01
    return head + b"".join([*recs[:90], bytes(bad), *recs[91:]])


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (_other_vehicle, "a log of vehicle 'X7', not B2's"),
        (_no_launch, "no launch: the trigger never fired"),
        (_cut, "truncated: 37 bytes of a cut record"),
        (_gap, "3 records missing after t ="),
        (_corrupt, "1 records fail their CRC"),
    ],
    ids=["other vehicle", "no launch", "truncated", "records missing", "corrupt"],
)
def test_a_log_that_cannot_be_fitted_is_one_line_and_nothing_is_written(
    make: Callable[[bytes], bytes],
    message: str,
    changed_logs: list[Logged],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    bad = tmp_path / "bad.b2l"
    bad.write_bytes(make(changed_logs[0].path.read_bytes()))
    out = tmp_path / "fitted.toml"
    code, stdout, err = _run(capsys, "fit-model", str(changed_logs[1].path), str(bad),
                             "--out", str(out), "--quiet")  # fmt: skip
    assert code == 1 and stdout == ""
    assert err.count("\n") == 1 and err.startswith("b2gs fit-model: error: ")
    assert message in err, err
    assert not out.exists()


def test_a_fit_that_does_not_converge_says_so_and_writes_nothing(
    changed_logs: list[Logged],
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    two_iterations = functools.partial(estimator.Options, max_iterations=2)
    monkeypatch.setattr(estimator, "Options", two_iterations)
    out, fig = tmp_path / "fitted.toml", tmp_path / "fit.png"
    code, _, err = _run(capsys, "fit-model", *(str(lg.path) for lg in changed_logs),
                        "--out", str(out), "--plot", str(fig), "--quiet")  # fmt: skip
    assert code == 1 and "did not converge in 2 iterations (nothing written)" in err
    assert not out.exists() and not fig.exists()
