"""Scans as other tools write them: IMTB's MIMO tables (dq and alpha-beta, CSV and .xlsx),
Z-tool's multi-port files and frame conversions, bench exports with title and units lines,
workbooks with several sheets.

Every fixture is ours, written here in the shape of the tool's real files (learned from the
tools' code: IMTB's ``IMTB_AC_immittace_toCSV`` header layout, Z-tool's ``np.savetxt`` of
complex columns) from an exact state-space device, so the expected values never come from
the code under test. The IMTB alpha-beta twin is built with the textbook relation
``Z_ab(f) = T Z_dq(f - f1) T^-1``, ``T = [[1, j], [1, -j]]``, written out below.
"""

import json
import re
from pathlib import Path

import numpy as np
import pytest

from apsam.app.cli.dispatch import main
from apsam.errors import InputError
from apsam.formats.detect import ScanOptions, detect_format, read_scan_file
from apsam.synthetic import devices as synthetic

F1 = 50.0
T = np.array([[1, 1j], [1, -1j]])
T_INV = np.linalg.inv(T)
#: IMTB-like injection plan: 1 Hz steps from 1 to 300 Hz, without f1 itself
F_INJ = np.array([f for f in np.arange(1.0, 301.0, 1.0) if f != F1])
PARTS = ("re", "im", "abs", "dB", "pha_rad", "pha_deg")


@pytest.fixture(scope="module")
def device():
    return synthetic.random_device(np.random.default_rng(11), 4)


def z_dq(device, f_dq):
    """The device impedance in the dq frame (q leading), the inverse of its admittance."""
    return np.linalg.inv(device.transfer(2j * np.pi * np.asarray(f_dq)))


def imtb_cells(z, fmt):
    """IMTB's six columns of one complex entry, printed with ``fmt``."""
    return [fmt(float(v)) for v in (z.real, z.imag, abs(z), 20 * np.log10(abs(z)), np.angle(z),
                             np.angle(z, deg=True))]


def write_imtb(path, f, z, frame="dq", fmt=repr, net=None):
    """A table in IMTB's MIMO layout (``f, Zdut_<frame>_11_re, ... _pha_deg, Zdut_..._12_re``;
    pandas writes floats with repr), with the network side ``Znet`` when given."""
    blocks = [("Zdut", z)] + ([("Znet", net)] if net is not None else [])
    header = ["f"] + [f"{b}_{frame}_{e}_{p}" for b, _ in blocks for e in ("11", "12", "21", "22")
                      for p in PARTS]
    lines = [",".join(header)]
    for k in range(len(f)):
        cells = [fmt(float(f[k]))]
        for _, m in blocks:
            for e in range(4):
                cells += imtb_cells(complex(m[k].reshape(4)[e]), fmt)
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n")
    return path


def imtb_twins(tmp_path, device, fmt=repr):
    """The dq file and its alpha-beta twin of one run (IMTB: f_dq = f_inj - f1, f_ab = f_inj)."""
    zdq = z_dq(device, F_INJ - F1)
    zab = T @ zdq @ T_INV
    pdq = write_imtb(tmp_path / "IM_Zdq_MIMO_sim_OP1posneg.csv", F_INJ - F1, zdq, "dq", fmt)
    pab = write_imtb(tmp_path / "IM_Zab_MIMO_sim_OP1posneg.csv", F_INJ, zab, "ab", fmt)
    return pdq, pab, zab


def on_grid(r, f):
    idx = np.searchsorted(r.freq_hz, f)
    assert np.allclose(r.freq_hz[idx], f, rtol=0, atol=1e-9)
    return r.matrix[idx]


# -- IMTB ------------------------------------------------------------------------------------
def test_imtb_dq_and_ab_twins_agree_exactly(tmp_path, device):
    """Both files detected by their header; read without --frame/--kind; converted to MSD they
    agree with each other and with the exact impedance to 1e-12 relative (repr prints 17
    digits: the differences are float rounding of the 2x2 transforms, measured ~1e-15)."""
    pdq, pab, _ = imtb_twins(tmp_path, device)
    assert detect_format(pdq) == detect_format(pab) == "imtb"
    rdq = read_scan_file(pdq, ScanOptions(f1_hz=F1))
    rab = read_scan_file(pab, ScanOptions(f1_hz=F1))
    assert rdq.kind == rab.kind == "impedance"
    assert rdq.meta["input_frame"] == "dq" and rab.meta["input_frame"] == "msd"
    a, b = on_grid(rdq, F_INJ), on_grid(rab, F_INJ)
    diag = np.array([[1, 0], [0, 1]], dtype=bool)
    rel = np.max(np.abs(a - b)[:, diag]) / np.max(np.abs(b)[:, diag])
    assert rel < 1e-12
    exact = np.linalg.inv(synthetic.admittance_msd(device, F_INJ, F1))
    assert np.max(np.abs(b - exact)) / np.max(np.abs(exact)) < 1e-12
    assert np.max(np.abs(a - exact)) / np.max(np.abs(exact)) < 1e-12
    # the dq file's rows below f1 (negative dq frequency) are measured MSD samples fp < f1
    assert rdq.freq_hz[0] == pytest.approx(-(300.0 - 2 * F1)) and 1.0 in rdq.freq_hz


def test_imtb_twins_printed_with_7_digits_agree_to_their_rounding(tmp_path, device):
    """Printed '%.6e' (a spreadsheet export): the polar columns pass the consistency check, and
    the dq and ab diagonals agree within the bound the printed digits give (half a unit in
    the 7th digit of each real and imaginary part, carried through T Z T^-1)."""
    pdq, pab, _ = imtb_twins(tmp_path, device, fmt=lambda v: f"{v:.6e}")
    a = on_grid(read_scan_file(pdq, ScanOptions(f1_hz=F1)), F_INJ)
    b = on_grid(read_scan_file(pab, ScanOptions(f1_hz=F1)), F_INJ)
    zdq = z_dq(device, F_INJ - F1)
    h = 5e-7 * np.sqrt(2)  # relative rounding of a complex entry printed with 7 digits
    # MSD diagonal = (Zdd + Zqq)/2 +- j (Zdq - Zqd)/2: its error is at most h/2 of the sum
    bound = h * np.abs(zdq).sum(axis=(1, 2)) / 2 + h * np.abs(b[:, 0, 0])
    assert np.all(np.abs(a[:, 0, 0] - b[:, 0, 0]) <= bound)
    assert np.max(np.abs(a[:, 0, 0] - b[:, 0, 0]) / np.abs(b[:, 0, 0])) > 1e-9  # not exact


def test_imtb_inconsistent_polar_column_names_row_and_column(tmp_path, device):
    p = write_imtb(tmp_path / "z.csv", F_INJ[:6] - F1, z_dq(device, F_INJ[:6] - F1))
    lines = p.read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[4].split(",")
    k = header.index("Zdut_dq_21_pha_deg")
    cells[k] = repr(float(cells[k]) + 0.01)  # a hundredth of a degree, far beyond 17 digits
    lines[4] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"z.csv, row 5, column Zdut_dq_21_pha_deg: .* does "
                       r"not match the _re/_im columns") as err:
        read_scan_file(p, ScanOptions(f1_hz=F1))
    assert "\n" not in str(err.value)
    # a wrapped phase (+360 deg) is the same phase
    cells[k] = repr(float(cells[k]) - 0.01 + 360.0)
    lines[4] = ",".join(cells)
    p.write_text("\n".join(lines) + "\n")
    read_scan_file(p, ScanOptions(f1_hz=F1))


def test_imtb_with_network_side_reads_the_device(tmp_path, device):
    f = F_INJ[:20] - F1
    z = z_dq(device, f)
    p = write_imtb(tmp_path / "both.csv", f, z, net=2.0 * z)
    r = read_scan_file(p, ScanOptions(f1_hz=F1))
    assert r.meta["imtb_has_znet"] is True and r.meta["imtb_columns"] == "Zdut_dq_*"
    exact = np.linalg.inv(synthetic.admittance_msd(device, r.freq_hz, F1))
    assert np.max(np.abs(r.matrix - exact)) / np.max(np.abs(exact)) < 1e-12


@pytest.mark.parametrize("opts, match", [
    (dict(), r"IMTB's files do not record the fundamental frequency: pass --f1"),
    (dict(f1_hz=F1, frame="dq-lag"), r"Zdut_dq_\* are IMTB's dq frame \(q leading d\): "
                                     r"--frame dq-lag contradicts them"),
    (dict(f1_hz=F1, kind="admittance"), r"the file says kind impedance, but --kind admittance"),
])
def test_imtb_options_are_checked_against_the_file(tmp_path, device, opts, match):
    p = write_imtb(tmp_path / "z.csv", F_INJ[:5] - F1, z_dq(device, F_INJ[:5] - F1))
    with pytest.raises(InputError, match=match):
        read_scan_file(p, ScanOptions(**opts))


@pytest.mark.parametrize("header, match", [
    ("f,Zdut_re,Zdut_im,Zdut_abs,Zdut_dB,Zdut_pha_rad,Zdut_pha_deg",
     r"IMTB's SISO \(one-sequence\) impedance Zdut: a 2\u00d72 coupled assessment needs the "
     r"coupling terms"),
    ("f," + ",".join(f"Zdut_dc_{e}_{p}" for e in ("11", "12", "21", "22") for p in ("re", "im")),
     r"IMTB's DC-terminal impedance"),
    ("f," + ",".join(f"Kdut_{e}_{p}" for e in ("11", "12", "21", "22") for p in ("re", "im")),
     r"IMTB's power Jacobian"),
    ("f,Pidxdut", r"IMTB's passivity index"),
])
def test_imtb_files_that_are_not_a_port_impedance_are_refused(tmp_path, header, match):
    n = len(header.split(","))
    p = tmp_path / "IM_x.csv"
    p.write_text(header + "\n" + "\n".join(",".join(["1.5"] * n) for _ in range(3)) + "\n")
    assert detect_format(p) == "imtb"
    with pytest.raises(InputError, match=match) as err:
        read_scan_file(p, ScanOptions(f1_hz=F1))
    assert "\n" not in str(err.value)


def test_imtb_xlsx_reads_like_its_csv(tmp_path, device):
    """IMTB saves each table as .xlsx too (one sheet, same columns): read by detection."""
    openpyxl = pytest.importorskip("openpyxl")
    pdq, _, _ = imtb_twins(tmp_path, device)
    book = openpyxl.Workbook()
    for line in pdq.read_text().splitlines():
        cells = line.split(",")
        book.active.append([c if c[0].isalpha() else float(c) for c in cells])
    x = tmp_path / "IM_Zdq_MIMO_sim_OP1posneg.xlsx"
    book.save(x)
    assert detect_format(x) == "imtb"
    rx = read_scan_file(x, ScanOptions(f1_hz=F1))
    rc = read_scan_file(pdq, ScanOptions(f1_hz=F1))
    assert np.array_equal(rx.freq_hz, rc.freq_hz)
    # openpyxl stores 16 significant digits (measured: up to 5.3e-16 relative off the double);
    # the dq -> MSD map adds a few ulp: 1e-14 relative bounds both
    assert np.max(np.abs(rx.matrix - rc.matrix)) / np.max(np.abs(rc.matrix)) < 1e-14


# -- Z-tool ----------------------------------------------------------------------------------
def write_ztool(path, names, f, matrices):
    """Z-tool's layout: header 'f' + signal names, rows of 1 + n^2 complex literals."""
    data = np.c_[np.asarray(f, dtype=complex), matrices.reshape(len(f), -1)]
    np.savetxt(path, data, delimiter="\t", header="\t".join(["f", *names]), comments="")
    return path


@pytest.mark.parametrize("names, match", [
    (["g1-1_d", "g1-1_q", "MMC1-2_d", "MMC1-2_q"],
     r"a 4\u00d74 \(2-port\) admittance \(g1-1: d,q; MMC1-2: d,q\): apsam assess takes one "
     r"AC port"),
    (["Port1-2_d", "Port1-2_q", "Port2-1_d", "Port2-1_q"], r"a 4\u00d74 \(2-port\)"),
    (["1DC-1_dc", "MMC1-1_d", "MMC1-1_q"],
     r"a 3\u00d73 AC/DC admittance \(AC port MMC1-1, DC 1DC-1\): give --dc-terminal"),
    (["dc-dc", "dc-d", "dc-q", "d-dc", "d-d", "d-q", "q-dc", "q-d", "q-q"],
     r"a 3\u00d73 AC/DC admittance \(Z-tool's dc-dq conversion"),
    (["1DC-2_dc", "2DC-2_dc", "3DC-2_dc"], r"a 3\u00d73 \(3-port, with DC\)"),
])
def test_ztool_multiport_files_are_refused_naming_the_port_count(tmp_path, names, match):
    # a header of signals has n names; the 3x3 dc-dq conversion names its 9 entries
    n = 3 if len(names) == 9 else len(names)
    f = np.arange(1.0, 6.0)
    rng = np.random.default_rng(0)
    m = rng.standard_normal((f.size, n, n)) + 1j * rng.standard_normal((f.size, n, n))
    p = write_ztool(tmp_path / "case#Y_AC#x#.txt", names, f, m)
    assert detect_format(p) == "ztool"
    with pytest.raises(InputError, match=match) as err:
        read_scan_file(p, ScanOptions(f1_hz=F1))
    assert "\n" not in str(err.value) and "cells" not in str(err.value)


@pytest.mark.parametrize("names, match", [
    (["alpha", "beta"], r"Z-tool's alpha-beta conversion"),
    (["pp", "pn", "np", "nn"], r"Z-tool's MSD or pn conversion"),
    (["theta2P", "V2P", "theta2Q", "V2Q"], r"Z-tool's power-flow Jacobian"),
])
def test_ztool_conversions_other_than_dq_leading_are_refused(tmp_path, names, match):
    f = np.arange(1.0, 6.0)
    p = write_ztool(tmp_path / "c.txt", names, f, np.ones((f.size, 2, 2), dtype=complex))
    with pytest.raises(InputError, match=match):
        read_scan_file(p, ScanOptions(f1_hz=F1))


def test_ztool_dq_leading_conversion_reads_as_dq(tmp_path, device):
    f = np.arange(1.0, 200.0, 0.5)
    p = write_ztool(tmp_path / "PCC-1_dq_leading.txt", ["dd", "dq", "qd", "qq"], f,
                    device.transfer(2j * np.pi * f))
    r = read_scan_file(p, ScanOptions(f1_hz=F1))
    assert r.meta["input_frame"] == "dq"
    exact = synthetic.admittance_msd(device, r.freq_hz, F1)
    assert np.max(np.abs(r.matrix - exact)) / np.max(np.abs(exact)) < 1e-12


def test_ztool_multiport_on_the_command_line_is_one_line_exit_2(tmp_path, capsys):
    """``apsam assess`` takes one AC port: a 4x4 is refused in one line (``apsam convert``
    writes it as our multi-port file: tests/test_network_cli.py)."""
    f = np.arange(1.0, 6.0)
    p = write_ztool(tmp_path / "line.txt", ["a_d", "a_q", "b_d", "b_q"], f,
                    np.ones((f.size, 4, 4), dtype=complex))
    code = main(["assess", str(p), "--r", "0.1", "--l", "1e-3", "--f1", "50"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "a 4\u00d74 (2-port) admittance" in err and "\n" not in err


# -- bench exports: title and units lines, workbooks ------------------------------------------
ENTRIES = ("dd", "dq", "qd", "qq")
COLMAP = "freq=f," + ",".join(f"{e}=Z{e}_mag:Z{e}_phase" for e in ENTRIES)


def bench_rows(f, z, title="2024-05-02 P=0.8pu"):
    """A bench export: a title padded to the table's width, the header, a units line (ohm and
    degrees: the file says impedance, linear magnitude), then the data."""
    width = 1 + 2 * len(ENTRIES)
    rows = [[title] + [""] * (width - 1),
            ["f"] + [n for e in ENTRIES for n in (f"Z{e}_mag", f"Z{e}_phase")],
            ["Hz"] + ["Ohm", "deg"] * len(ENTRIES)]
    flat = z.reshape(-1, 4)
    for k in range(len(f)):
        rows.append([float(f[k])] + [float(v) for e in range(4)
                                     for v in (abs(flat[k, e]), np.angle(flat[k, e], deg=True))])
    return rows


def test_title_and_units_lines_of_a_csv_export_are_found(tmp_path, device):
    f = np.arange(1.0, 120.0, 1.0)
    z = z_dq(device, f)
    p = tmp_path / "bench.csv"
    p.write_text("\n".join(",".join(c if isinstance(c, str) else repr(c) for c in row)
                           for row in bench_rows(f, z)) + "\n")
    # no --kind, --mag, --phase: the units line says ohm (impedance, linear) and deg
    r = read_scan_file(p, ScanOptions(columns=COLMAP, frame="dq", f1_hz=F1))
    assert r.kind == "impedance" and r.meta["title"] == "2024-05-02 P=0.8pu"
    exact = np.linalg.inv(synthetic.admittance_msd(device, r.freq_hz, F1))
    # magnitude and degrees: a cos/sin round per value
    assert np.max(np.abs(r.matrix - exact)) / np.max(np.abs(exact)) < 1e-12
    with pytest.raises(InputError, match=r"the units line says impedance, but --kind admittance"
                       r"|the file says kind impedance, but --kind admittance"):
        read_scan_file(p, ScanOptions(columns=COLMAP, frame="dq", f1_hz=F1, kind="admittance"))
    # a line under the header that is neither units nor data is named, not skipped
    text = p.read_text().splitlines()
    text.insert(3, "calibrated,yes" + "," * 8)
    p.write_text("\n".join(text) + "\n")
    with pytest.raises(InputError, match=r"bench.csv, row 4: neither a units line apsam reads "
                       r"\(Hz, ohm, S, deg, rad, dB, pu, -\) nor a data row under the header "
                       r"\(row 2\)"):
        read_scan_file(p, ScanOptions(columns=COLMAP, frame="dq", f1_hz=F1))
    # a scaled unit (mS, kOhm) would be read 1000 times off: refused, not ignored
    del text[3]
    text[2] = text[2].replace("Ohm", "kOhm")
    p.write_text("\n".join(text) + "\n")
    with pytest.raises(InputError, match=r"bench.csv, row 3: neither a units line apsam reads"):
        read_scan_file(p, ScanOptions(columns=COLMAP, frame="dq", f1_hz=F1))
    # per unit said by the units line needs the bases, and --units si contradicts it
    p.write_text("\n".join(text).replace("kOhm", "pu") + "\n")
    with pytest.raises(InputError, match=r"per-unit data need --base-mva"):
        read_scan_file(p, ScanOptions(columns=COLMAP, frame="dq", f1_hz=F1, kind="impedance"))
    with pytest.raises(InputError, match=r"the file says units pu, but --units si"):
        read_scan_file(p, ScanOptions(columns=COLMAP, frame="dq", f1_hz=F1, kind="impedance",
                                      units="si"))


@pytest.fixture()
def workbook(tmp_path, device):
    """Two operating points, one per sheet (OP2: the device's admittance doubled)."""
    openpyxl = pytest.importorskip("openpyxl")
    f = np.arange(1.0, 60.0, 1.0)
    book = openpyxl.Workbook()
    book.active.title = "OP1"
    for row in bench_rows(f, z_dq(device, f), "OP1 P=0.8pu"):
        book.active.append(row)
    sheet = book.create_sheet("OP2")
    for row in bench_rows(f, z_dq(device, f) / 2.0, "OP2 P=1.0pu"):
        sheet.append(row)
    path = tmp_path / "bench.xlsx"
    book.save(path)
    return path, f


def test_workbook_sheet_by_name_or_index(workbook, device):
    path, _f = workbook
    opts = dict(columns=COLMAP, frame="dq", f1_hz=F1)
    by_name = read_scan_file(path, ScanOptions(sheet="OP2", **opts))
    by_index = read_scan_file(path, ScanOptions(sheet="2", **opts))
    assert np.array_equal(by_name.matrix, by_index.matrix)
    assert by_name.meta["title"] == "OP2 P=1.0pu"
    exact = np.linalg.inv(2.0 * synthetic.admittance_msd(device, by_name.freq_hz, F1))
    # openpyxl stores 16 digits (5e-16 relative) and magnitude/degree rounds add ~1e-15
    assert np.max(np.abs(by_name.matrix - exact)) / np.max(np.abs(exact)) < 1e-12


@pytest.mark.parametrize("sheet, match", [
    (None, r"bench.xlsx: the workbook has 2 sheets \('OP1', 'OP2'\): pass --sheet NAME or "
           r"--sheet INDEX"),
    ("3", r"--sheet 3: the workbook has 2 sheets"),
    ("OP9", r"--sheet 'OP9': no such sheet"),
])
def test_workbook_sheet_errors(workbook, sheet, match):
    path, _ = workbook
    with pytest.raises(InputError, match=match):
        read_scan_file(path, ScanOptions(columns=COLMAP, frame="dq", f1_hz=F1, sheet=sheet))


def test_workbook_bad_cell_names_sheet_row_and_column(tmp_path, workbook):
    openpyxl = pytest.importorskip("openpyxl")
    path, _ = workbook
    book = openpyxl.load_workbook(path)
    book["OP1"]["F6"] = "n/a"  # row 6, column F: Zqd_mag (f, 2 columns per entry)
    book.save(path)
    with pytest.raises(InputError, match=r"bench.xlsx, sheet OP1, row 6, column Zqd_mag: "
                       r"'n/a' is not a number"):
        read_scan_file(path, ScanOptions(columns=COLMAP, frame="dq", f1_hz=F1, sheet="OP1"))


def test_sheet_option_on_a_text_file_and_a_broken_workbook(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text("f,x\n1,2\n")
    with pytest.raises(InputError, match=r"a.csv: --sheet applies to workbooks"):
        read_scan_file(p, ScanOptions(columns=COLMAP, frame="dq", f1_hz=F1, sheet="1"))
    # an .xls that is not a workbook: one line (no maintained library writes real .xls
    # files, so the legacy format's reading is not exercised here beyond this dispatch)
    q = tmp_path / "old.xls"
    q.write_text("not a workbook")
    with pytest.raises(InputError, match=r"old.xls: cannot read the workbook") as err:
        read_scan_file(q, ScanOptions(columns=COLMAP, frame="dq", f1_hz=F1))
    assert "\n" not in str(err.value)


def test_sheet_reaches_the_command_line(workbook, tmp_path, capsys, device):
    path, _ = workbook
    out = tmp_path / "op1.csv"
    code = main(["convert", str(path), str(out), "--format", "columns", "--columns", COLMAP,
                 "--frame", "dq", "--f1", "50", "--sheet", "OP1"])
    assert code == 0, capsys.readouterr().err
    r = read_scan_file(out)
    exact = np.linalg.inv(synthetic.admittance_msd(device, r.freq_hz, F1))
    assert r.kind == "impedance"
    assert np.max(np.abs(r.matrix - exact)) / np.max(np.abs(exact)) < 1e-12
    code = main(["convert", str(path), str(tmp_path / "x.csv"), "--format", "columns",
                 "--columns", COLMAP, "--frame", "dq", "--f1", "50"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "pass --sheet NAME" in err and "\n" not in err


def test_our_csv_out_of_order_is_sorted_with_a_warning(tmp_path, device):
    """Our own CSV: rows out of frequency order are sorted, said in a warning (the rows carry
    their frequency, so the order is not a guess); a foreign table refuses them
    (test_scan_formats.py: 'not above the previous row')."""
    f = np.array([1.0, 3.0, 2.0, 4.0])
    y = synthetic.admittance_msd(device, f, F1).reshape(-1, 4)
    p = tmp_path / "ours.csv"
    rows = [",".join(repr(float(v)) for v in (f[k], *[x for e in range(4)
                                                     for x in (y[k, e].real, y[k, e].imag)]))
            for k in range(4)]
    p.write_text("# f1_hz = 50\nfreq_hz,y11_re,y11_im,y12_re,y12_im,y21_re,y21_im,y22_re,"
                 "y22_im\n" + "\n".join(rows) + "\n")
    with pytest.warns(UserWarning, match="frequencies were not increasing; the data were sorted"):
        r = read_scan_file(p)
    assert np.array_equal(r.freq_hz, np.sort(f))


def test_imtb_table_of_both_sides_gives_the_grid_its_network_side(tmp_path, capsys, device):
    """``--grid`` on the same IMTB table reads Znet (here a series R-L written by hand in the
    q-leading dq frame: Z = R + L (s + w1 [[0, -1], [1, 0]])): the assessment equals the one
    against --r/--l, not the device against itself."""
    r_ohm, l_h, w1 = 1.0, 0.01, 2 * np.pi * F1
    f = F_INJ - F1
    znet = np.empty((f.size, 2, 2), dtype=complex)
    znet[:, 0, 0] = znet[:, 1, 1] = r_ohm + 2j * np.pi * f * l_h
    znet[:, 0, 1], znet[:, 1, 0] = -w1 * l_h, w1 * l_h
    p = write_imtb(tmp_path / "IM_Zdq_MIMO_both.csv", f, z_dq(device, f), net=znet)
    runs = []
    for grid in (["--grid", str(p)], ["--r", str(r_ohm), "--l", str(l_h)]):
        code = main(["assess", str(p), "--f1", "50", "--json", *grid])
        out, err = capsys.readouterr()
        assert code == 0, err
        runs.append(json.loads(out))
    a, b = runs
    assert (a["stable"], a["rhp_zeros"], a["resolved"]) == (b["stable"], b["rhp_zeros"],
                                                            b["resolved"])
    # the exact closed-loop zero: -17.757 + j7.397 1/s (synthetic.closed_loop_zeros_msd)
    exact = synthetic.closed_loop_zeros_msd(device, F1, r_ohm, l_h)
    assert a["critical_pole"]["real"] == pytest.approx(b["critical_pole"]["real"], rel=1e-6)
    assert np.min(np.abs(exact - complex(a["critical_pole"]["real"],
                                         a["critical_pole"]["imag"]))) < 1e-3


DATA = Path(__file__).resolve().parent / "data"


def test_legacy_xls_workbook_reads_like_its_text_twin():
    """A real .xls (BIFF8, written by LibreOffice from our own synthetic table:
    tests/data/make_bench_workbook.py) reads by sheet name and index like the CSV twin of
    the same sheet; BIFF8 stores 8-byte doubles, the twin 17 digits: 1e-14 relative bounds
    their difference and the cos/sin of the degrees."""
    opts = dict(columns=COLMAP, frame="dq", f1_hz=F1)
    xls = read_scan_file(DATA / "bench_two_sheets.xls", ScanOptions(sheet="OP2", **opts))
    by_index = read_scan_file(DATA / "bench_two_sheets.xls", ScanOptions(sheet="2", **opts))
    csv = read_scan_file(DATA / "bench_two_sheets_OP2.csv", ScanOptions(**opts))
    assert xls.kind == csv.kind == "impedance" and xls.meta["title"] == "OP2 P=1.0pu"
    assert np.array_equal(xls.freq_hz, csv.freq_hz) and xls.freq_hz.size == 2 * 30
    assert np.array_equal(xls.matrix, by_index.matrix)
    assert np.max(np.abs(xls.matrix - csv.matrix)) / np.max(np.abs(csv.matrix)) < 1e-14
    op1 = read_scan_file(DATA / "bench_two_sheets.xls", ScanOptions(sheet="OP1", **opts))
    # OP1 holds twice OP2's impedance (the generator's construction)
    assert np.max(np.abs(op1.matrix - 2 * xls.matrix)) / np.max(np.abs(op1.matrix)) < 1e-14


# -- Z-tool's 3x3 AC/DC scans ----------------------------------------------------------------
def _write_acdc(path, names, f, y3):
    """A 3x3 scan in Z-tool's layout (np.savetxt of complex rows, tabs; its header names)."""
    data = np.c_[np.asarray(f, dtype=complex), y3.reshape(len(f), 9)]
    np.savetxt(path, data, delimiter="\t", header="f\t" + "\t".join(names), comments="")
    return path


def _terminated_by_solving(y3, ac, dc, r_ohm):
    """The AC 2x2 with the DC side on ``r_ohm`` (None: open), from the 3x3 by solving the
    port equations per frequency and unit AC voltage, not by a formula: unknowns
    ``(i_d, i_q, i_dc, v_dc)``, equations ``i = Y v`` (3 rows) and ``v_dc + R i_dc = 0``
    (open: ``i_dc = 0``)."""
    out = np.empty((y3.shape[0], 2, 2), dtype=complex)
    for k, y in enumerate(y3):
        for col in range(2):
            v_ac = np.zeros(2)
            v_ac[col] = 1.0
            a = np.zeros((4, 4), dtype=complex)
            b = np.zeros(4, dtype=complex)
            rows = [ac[0], ac[1], dc]
            for n, row in enumerate(rows):   # i_row - Y[row, dc] v_dc = Y[row, ac] v_ac
                a[n, n] = 1.0
                a[n, 3] = -y[row, dc]
                b[n] = y[row, ac[0]] * v_ac[0] + y[row, ac[1]] * v_ac[1]
            if r_ohm is None:
                a[3, 2] = 1.0
            else:
                a[3, 3], a[3, 2] = 1.0, r_ohm
            out[k, :, col] = np.linalg.solve(a, b)[:2]
    return out


@pytest.mark.parametrize("order", ["dc first", "dc last"])
def test_ztool_acdc_scan_reads_as_its_ac_port_with_the_dc_side_terminated(tmp_path, order):
    """A 3x3 AC/DC admittance in Z-tool's layout (an MMC's ``1DC-1_dc`` and ``MMC1-1_d``,
    ``_q``; our own random rational entries, q lagging): read with ``dc_terminal`` fixed,
    open or 2.5 ohm it is the AC port's 2x2 obtained by solving the port equations with that
    termination (written as a one-port Z-tool file and read by the tested one-port reader):
    to 1e-12. Without ``dc_terminal`` it is refused in one line; on a one-port file the
    option is refused."""
    rng = np.random.default_rng(4)
    f = np.arange(1.0, 61.0, 1.0)
    s = 2j * np.pi * f
    poles = -rng.uniform(5, 50, 3) + 1j * rng.uniform(-200, 200, 3)
    res = rng.normal(size=(3, 3, 3)) + 1j * rng.normal(size=(3, 3, 3))
    y3 = np.eye(3)[None] * 0.1 + sum(res[m][None] / (s[:, None, None] - poles[m])
                                     for m in range(3))
    names = ["1DC-1_dc", "MMC1-1_d", "MMC1-1_q"]
    ac, dc = (1, 2), 0
    if order == "dc last":
        perm = [1, 2, 0]
        y3 = y3[:, perm][:, :, perm]
        names = [names[i] for i in perm]
        ac, dc = (0, 1), 2
    path = _write_acdc(tmp_path / "acdc.txt", names, f, y3)
    for term, r_ohm in (("fixed", 0.0), ("open", None), ("2.5", 2.5)):
        ref_lag = _terminated_by_solving(y3, ac, dc, r_ohm)
        one = tmp_path / f"ref-{term}.txt"
        np.savetxt(one, np.c_[f.astype(complex), ref_lag.reshape(-1, 4)], delimiter="\t",
                   header="f\tMMC1-1_d\tMMC1-1_q", comments="")
        want = read_scan_file(one, ScanOptions(f1_hz=50.0))
        got = read_scan_file(path, ScanOptions(f1_hz=50.0, dc_terminal=term))
        assert np.array_equal(got.freq_hz, want.freq_hz)
        err = np.max(np.abs(got.matrix - want.matrix)) / np.max(np.abs(want.matrix))
        assert err <= 1e-12, (term, err)
        assert got.meta["dc_block"] == "1DC-1" and got.meta["scan_block"] == "MMC1-1"
    with pytest.raises(InputError, match=re.escape("give --dc-terminal fixed|open|OHM")) as exc:
        read_scan_file(path, ScanOptions(f1_hz=50.0))
    assert "\n" not in str(exc.value)
    with pytest.raises(InputError, match="is not fixed, open or a resistance"):
        read_scan_file(path, ScanOptions(f1_hz=50.0, dc_terminal="-1"))
    with pytest.raises(InputError, match="--dc-terminal is for a Z-tool 3\u00d73 AC/DC scan"):
        read_scan_file(tmp_path / "ref-fixed.txt", ScanOptions(f1_hz=50.0, dc_terminal="open"))


def test_cli_convert_takes_an_acdc_scan_with_its_dc_terminal(tmp_path):
    """``apsam convert IN OUT --dc-terminal fixed``; without it one line, exit 2."""
    rng = np.random.default_rng(6)
    f = np.arange(1.0, 41.0, 1.0)
    y3 = np.eye(3)[None] * (0.2 + 0.01j * f[:, None, None]) + 0.01 * rng.normal(size=(1, 3, 3))
    path = _write_acdc(tmp_path / "acdc.txt", ["1DC-1_dc", "MMC1-1_d", "MMC1-1_q"], f, y3)
    assert main(["convert", str(path), str(tmp_path / "y.csv"), "--f1", "50",
                 "--dc-terminal", "fixed"]) == 0
    assert main(["convert", str(path), str(tmp_path / "z.csv"), "--f1", "50"]) == 2
