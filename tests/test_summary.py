"""The report's first page: the answer first (decisions in words), then every warning that makes
it thinner than it looks, then the models; tables of other stages read whatever columns exist."""

import json
import re

import numpy as np
import pandas as pd

from trackuq.dynamics.indicators import INDICATOR_LABELS
from trackuq.report import summary


def _inputs(tmp_path, delta=(0.0, 0.0, 0.0, 0.0), n_real=4, taus=(0, 1)):
    g = tmp_path / "global.json"
    g.write_text(json.dumps({"n_records": 10, "n_eta": 3, "energy_captured": 0.99,
                             "pca_residual": {"lateral": 0.1}, "skipped_records": [
                                 {"file": "line/measurements/S9/tau_1.csv", "reason": "bad"}]}))
    d = tmp_path / "delta.json"
    d.write_text(json.dumps({"delta_opt": list(delta), "max_loglik": 1.0}))
    p = tmp_path / "projection.csv"
    pd.DataFrame({"tau": list(taus), "residual_lateral": 0.1}).to_csv(p, index=False)
    c_sim = {}
    for tau in taus:
        f = tmp_path / f"c_sim_{tau}.csv"
        t = pd.DataFrame({"realization": range(n_real), "status": ["ok"] * (n_real - 1) +
                          ["diverged"], "reason": ""})
        for lab in INDICATOR_LABELS:
            t[lab] = 1.0
        t.to_csv(f, index=False)
        c_sim[("S1", tau)] = str(f)
    r = tmp_path / "ranking.csv"
    pd.DataFrame([{"rank": 1, "stretch_id": "S1", "indicator": "c5", "status": "forecast",
                   "date": "2025-08-12", "band_low": "2024-03-18", "band_high": "2026-05-16",
                   "reason": "trend of c5", "n_realizations": n_real, "n_inspections": 2,
                   "warnings": "few inspections"}]).to_csv(r, index=False)
    th = tmp_path / "thresholds.csv"
    pd.DataFrame({"indicator": list(INDICATOR_LABELS), "description": "x",
                  "value": [3.0] * 4 + [45152.5] * 5, "unit": ["m/s^2"] * 4 + ["N"] * 5,
                  "source": "UIC 518"}).to_csv(th, index=False)
    chk = tmp_path / "check.json"
    chk.write_text(json.dumps({"data_dir": "data/my_line", "n_files": 3, "errors": [
        {"file": "line/measurements/S2/tau_0.csv", "message": "looks like the absolute gauge"}],
        "warnings": []}))
    return dict(global_summary_path=g, delta_paths={"S1": str(d)},
                projection_paths={"S1": str(p)}, noise_paths={}, c_sim_paths=c_sim,
                ranking_path=r, thresholds_path=th, data_set="myline", data_dir="line",
                noise_source="none", data_check_path=chk)


def test_answer_first_then_every_warning(tmp_path):
    page = summary.build_summary(**_inputs(tmp_path))
    assert page.index("The answer") < page.index("Read before acting") < page.index("Global model")
    answer = page[page.index("The answer"):page.index("Read before acting")]
    assert "plan maintenance" in answer and "2024-03-18 to 2026-05-16" in answer
    assert "c5, Y_R + Y_L" in answer and "few inspections" in answer
    warnings = page[page.index("Read before acting"):page.index("The data set and the run")]
    for phrase in ("No model-error output noise was applied", "deterministic",
                   "3 usable realizations", "2 inspection(s)", "2 realization(s) diverged",
                   "absolute gauge", "left out of the global model"):
        assert phrase in warnings, phrase
    assert "45.15" in page and "45152" not in page  # forces in kN
    assert "Not available" in page  # no output noise, no vehicle characteristics


def test_no_warning_on_a_sound_run(tmp_path):
    args = _inputs(tmp_path, delta=(0.3, 0.2, 0.1, 0.4), n_real=200, taus=(0, 1, 2, 3))
    args["noise_source"] = "campaign"
    args["global_summary_path"].write_text(json.dumps(
        {"n_records": 10, "n_eta": 3, "energy_captured": 0.99, "pca_residual": {}}))
    args["data_check_path"].write_text(json.dumps({"n_files": 3, "errors": [], "warnings": []}))
    page = summary.build_summary(**args)
    warnings = page[page.index("Read before acting"):page.index("The data set and the run")]
    assert warnings.count("class='warn'") == 1 and "4 realization(s) diverged" in warnings


def test_data_folder_is_the_one_the_data_check_read(tmp_path):
    """The workflow passes no folder: the page names the one recorded by the data check."""
    args = _inputs(tmp_path)
    assert "<td>line</td>" in summary.build_summary(**args)
    del args["data_dir"]
    page = summary.build_summary(**args)
    assert "<td>data/my_line</td>" in page and "<td>line</td>" not in page


def test_answer_for_the_report_landing_page(tmp_path):
    args = _inputs(tmp_path)
    text = summary.answer_rst(args["ranking_path"], 0.05, no_output_noise=True)
    lines = text.splitlines()
    assert lines[0].startswith("- **No model-error output noise was applied**")
    assert lines[1].startswith("- **S1**: plan maintenance, 2025-08-12. Plan maintenance by "
                               "2024-03-18")  # the early end of the band (decisions.wording)
    from docutils.core import publish_parts  # what the report renders it with

    body = publish_parts(text, writer_name="html",
                         settings_overrides={"report_level": 1})["html_body"]
    assert "system-message" not in body and "output_noise_model" in body
    assert summary.answer_rst(tmp_path / "absent.csv", 0.05) == ""


def test_delta_zero_warning_says_what_the_indicators_do(tmp_path):
    """delta_opt = 0 while c1 varies across the realizations (delta drawn per realization, or
    any other source of spread): the warning must not claim a zero spread, and must report the
    measured one; with no spread it says so, and where the spread of C_mod then comes from.
    Broken once: the old wording (spread zero whatever the files): the first assertion failed.
    """
    args = _inputs(tmp_path, n_real=50)
    for path in args["c_sim_paths"].values():
        t = pd.read_csv(path)
        t["c1"] = 1.0 + 0.71 * np.random.default_rng(3).standard_normal(len(t))
        t.to_csv(path, index=False)
    page = summary.build_summary(**args)
    assert "spread of the indicators is zero" not in page
    assert "still vary across the realizations" in page and "c1 0.7" in page
    quiet = summary.delta_zero_warning("S1", [], False, True)
    assert "C_sim are the same in every realization" in quiet and "B_out alone" in quiet
    assert "0 or 1" in summary.delta_zero_warning("S1", [], False, False)


def test_realization_counts_say_how_often_the_train_met_its_flanges(tmp_path):
    """The run table's flange-contact share per realization becomes, per stretch, the share of
    runs with flange contact and the mean share of distance (the report's vehicle-runs table)."""
    import pandas as pd

    from trackuq.report.summary import realization_counts

    paths = {}
    for tau, shares in ((0, [0.0, 0.0, 0.1, 0.0]), (1, [0.2, 0.0, 0.0, 0.1])):
        path = tmp_path / f"c_sim_{tau}.csv"
        pd.DataFrame({"status": "ok", "reason": "", "flange_contact_share": shares}).to_csv(
            path, index=False)
        paths[("S1", tau)] = str(path)
    row = realization_counts(paths).iloc[0]
    assert row["realizations"] == 8
    assert row["runs in flange contact"] == 3 / 8
    assert abs(row["distance in flange contact (mean share)"] - 0.4 / 8) < 1e-12


def test_campaign_runs_per_class_counted_by_class_and_status(tmp_path):
    """The simulated campaign runs come one file per class (simulated_runs/<class>.csv);
    the page counts them per class and status. Broken once: reading the first file only, the
    curve_entrance row was missing."""
    files = []
    for cls, status in (("tangent", ["ok", "ok", "safety"]), ("curve_entrance", ["ok"])):
        f = tmp_path / f"{cls}.csv"
        pd.DataFrame({"run_id": [f"R{i}" for i in range(len(status))],
                      "status": status}).to_csv(f, index=False)
        files.append(f)
    page = summary.build_summary(**_inputs(tmp_path), campaign_runs_path=files)
    table = page[page.index("Campaign runs through the train model"):]
    table = re.sub(r">\s+<", "><", table[:table.index("</table>")])
    for row in ("<td>tangent</td><td>ok</td><td>2</td>",
                "<td>tangent</td><td>safety</td><td>1</td>",
                "<td>curve_entrance</td><td>ok</td><td>1</td>"):
        assert row in table, (row, table)
