"""Network runs recorded and streamed as single-device runs are (``apsam simulate
--scenario NETWORK``, :func:`emt.farm.simulation.simulate_stream`, :mod:`emt.recording`).

Reference: one in-memory :func:`emt.farm.simulation.simulate` run (a single kernel call),
independent of the chunking: the chunks continue each other on the same steps, so the
streamed record must equal it bit for bit (same process, same machine).
"""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from emt.devices.dfig.model import N_STATES, X_VDC
from emt.farm.report import solve_network
from emt.farm.simulation import record_channels, simulate, simulate_stream
from emt.recording import MemorySink, PartsWriter, read_meta, read_waveforms

T_END, DECIMATE = 0.02, 3       # 1000 steps of 20 us: not a multiple of the decimation


@functools.cache
def _farm():
    return solve_network("wind-farm")


def test_streamed_record_is_the_one_run(tmp_path, capsys):
    """``--memory-mb 0.1`` streams to parts (at least 5) and the record equals the
    in-memory ``waveforms.npz`` and one ``simulate`` run bit for bit: every channel, the
    times every ``DECIMATE`` steps; the run ends at ``T_END`` (its last step, not its last
    recorded row)."""
    from apsam.app.cli.dispatch import main

    fp, op, _ = _farm()
    for name, extra in (("mem", []), ("parts", ["--memory-mb", "0.1"])):
        assert main(["simulate", "--scenario", "wind-farm", "--t-end", str(T_END),
                     "--decimate", str(DECIMATE), "--json", *extra,
                     "--out", str(tmp_path / name)]) == 0
        res = json.loads(capsys.readouterr().out)
        assert res["status"] == "complete" and res["t_stop"] == pytest.approx(T_END)
        assert res["record"]["layout"] == ("npz" if name == "mem" else "parts")
    mem, parts = read_waveforms(tmp_path / "mem"), read_waveforms(tmp_path / "parts")
    assert read_meta(tmp_path / "parts")["parts"] >= 5 and parts.status == "complete"
    assert tuple(mem.channels) == tuple(parts.channels) == record_channels(fp)
    ref = simulate(fp, op, T_END, dt=20e-6, decimate=DECIMATE)
    assert np.array_equal(mem.t, ref.t) and np.array_equal(parts.t, ref.t)
    assert mem.t.size == 1000 // DECIMATE + 1
    for k, u in enumerate(fp.units):
        for rec in (mem, parts):
            assert np.array_equal(rec.channels[f"{u.name}.i_g_d"], ref.i_g[:, k].real)
            assert np.array_equal(rec.channels[f"{u.name}.i_g_q"], ref.i_g[:, k].imag)
            assert np.array_equal(rec.channels[f"{u.name}.v_dc"], ref.x[:, k * N_STATES + X_VDC])
    o = fp.bus_int[fp.network.bus_index("hub"), 0]
    assert np.array_equal(parts.channels["hub.v_q"], ref.x[:, o + 1])


def test_record_picks_channels_and_refuses_unknown(tmp_path, capsys):
    """``--record`` keeps only the named channels; an unknown one is one line (exit 2)."""
    from apsam.app.cli.dispatch import main

    assert main(["simulate", "--scenario", "wind-farm", "--t-end", "0.002", "--json",
                 "--record", "wt08.i_g_d,hub.v_d",
                 "--out", str(tmp_path / "r")]) == 0
    capsys.readouterr()
    rec = read_waveforms(tmp_path / "r")
    assert tuple(rec.channels) == ("wt08.i_g_d", "hub.v_d")
    assert main(["simulate", "--scenario", "wind-farm", "--t-end", "0.002",
                 "--record", "wt08.p_w", "--out", str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip()
    assert "no channel 'wt08.p_w'" in err and "\n" not in err


def test_interrupted_stream_keeps_a_readable_record(tmp_path):
    """A stop request between chunks ends the run as ``interrupted`` after the first chunk;
    the parts written are readable and equal the one run's rows up to there."""
    fp, op, _ = _farm()
    names = record_channels(fp)
    sink = PartsWriter(tmp_path / "w", names, {"network": "wind-farm"})
    summary = simulate_stream(fp, op, T_END, sink, decimate=DECIMATE, rows_per_chunk=50,
                              should_stop=lambda: True)
    sink.close(summary.status, summary.to_json())
    assert summary.status == "interrupted" and summary.rows == 50
    assert summary.t_stop == pytest.approx(49 * DECIMATE * 20e-6)
    rec = read_waveforms(tmp_path / "w")
    assert rec.status == "interrupted"
    ref = simulate(fp, op, T_END, dt=20e-6, decimate=DECIMATE)
    assert np.array_equal(rec.t, ref.t[:50])
    assert np.array_equal(rec.channels["wt01.i_g_d"], ref.i_g[:50, 0].real)
    mem = MemorySink(names)
    whole = simulate_stream(fp, op, T_END, mem, decimate=DECIMATE, rows_per_chunk=7)
    assert whole.status == "complete" and whole.rows == ref.t.size
    assert np.array_equal(mem.arrays()[1]["wt10.i_g_q"], ref.i_g[:, 9].imag)
