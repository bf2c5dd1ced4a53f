"""OpenRocket import: a RORO1-class design with air brakes, written by hand for this test as an
OpenRocket 1.10 document (zipped like OpenRocket's own, gzipped and plain), checked against hand
calculations that do not use the importer's code:

- masses from the solids' volumes (cones, frustums and tubes by their closed forms, fins by the
  shoelace polygon formula), centre of mass as the mass-weighted mean of the parts' centroids;
- the centre of pressure by Barrowman's equations (nose cone C_N_alpha = 2 at 2/3 of its length,
  conical boat-tail 2((d_aft/d)^2 - 1) at its own centroid, fins with the interference factor
  1 + r/(s + r)) at Mach 0; tolerances: mass and CG 0.5 %, CP 1 cm, margin 0.1 calibre (our
  model adds the Mach 0.1 compressibility and the fins' finite-thickness terms).

The file's stored simulation (where OpenRocket writes its results) holds these hand figures
(19.69 kg, CG 1.773 m, CP 1.987 m, 1.36 cal at lift-off with the M2100G), so the import's
"ours beside OpenRocket's" table reads ours against the hand values.
"""
import gzip
import math
import zipfile

import numpy as np
import pytest

from apogee_ctl import load_rocket
from apogee_ctl.cli import main
from apogee_ctl.logs.openrocket import read_ork

RHO_GF, RHO_PLY = 1850.0, 700.0
R, T = 0.079, 0.003               # body radius, wall
LN, LB, LT, R_AFT = 0.55, 2.0, 0.10, 0.06
ROOT, TIP, SWEEP, SPAN, FT = 0.35, 0.12, 0.20, 0.20, 0.005
MOUNT_L, MOUNT_R, MOUNT_T, OVERHANG = 0.6, 0.051, 0.002, 0.10

ORK = f"""<?xml version='1.0' encoding='utf-8'?>
<openrocket version="1.10" creator="hand-written test design">
  <rocket>
    <name>RORO1-class air-brake test rocket</name>
    <motorconfiguration configid="c1" default="true"><stage number="0" active="true"/></motorconfiguration>
    <referencetype>maximum</referencetype>
    <subcomponents>
      <stage>
        <name>Sustainer</name>
        <subcomponents>
          <nosecone>
            <name>Nose cone</name>
            <material type="bulk" density="{RHO_GF}">Fiberglass</material>
            <length>{LN}</length><thickness>{T}</thickness>
            <shape>conical</shape><shapeparameter>0.0</shapeparameter>
            <aftradius>auto</aftradius>
          </nosecone>
          <bodytube>
            <name>Airframe</name>
            <material type="bulk" density="{RHO_GF}">Fiberglass</material>
            <length>{LB}</length><thickness>{T}</thickness><radius>{R}</radius>
            <subcomponents>
              <masscomponent><name>Avionics</name><axialoffset method="top">0.05</axialoffset>
                <packedlength>0.2</packedlength><packedradius>0.07</packedradius><mass>2.5</mass></masscomponent>
              <masscomponent><name>Air brake mechanism</name><axialoffset method="top">1.0</axialoffset>
                <packedlength>0.1</packedlength><packedradius>0.07</packedradius><mass>1.2</mass></masscomponent>
              <parachute><name>Main</name><axialoffset method="top">0.3</axialoffset>
                <packedlength>0.25</packedlength><packedradius>auto</packedradius>
                <material type="surface" density="0.067">Ripstop nylon</material>
                <diameter>2.0</diameter><linecount>8</linecount><linelength>2.0</linelength>
                <linematerial type="line" density="0.0018">Nylon cord</linematerial></parachute>
              <bulkhead><name>Avionics bulkhead</name><axialoffset method="top">0.6</axialoffset>
                <material type="bulk" density="{RHO_PLY}">Plywood</material>
                <length>0.01</length><outerradius>auto</outerradius>
                <overridemass>0.25</overridemass></bulkhead>
              <innertube><name>Motor mount</name><axialoffset method="bottom">0.0</axialoffset>
                <material type="bulk" density="{RHO_GF}">Fiberglass</material>
                <length>{MOUNT_L}</length><outerradius>{MOUNT_R}</outerradius><thickness>{MOUNT_T}</thickness>
                <motormount><overhang>{OVERHANG}</overhang>
                  <motor configid="c1"><type>reload</type><manufacturer>AeroTech</manufacturer>
                    <designation>M2100G</designation><diameter>0.098</diameter><length>0.597</length></motor>
                </motormount></innertube>
              <centeringring><name>Fore ring</name><axialoffset method="bottom">-0.5</axialoffset>
                <material type="bulk" density="{RHO_PLY}">Plywood</material>
                <length>0.006</length><outerradius>auto</outerradius><innerradius>auto</innerradius></centeringring>
              <centeringring><name>Aft ring</name><axialoffset method="bottom">-0.05</axialoffset>
                <material type="bulk" density="{RHO_PLY}">Plywood</material>
                <length>0.006</length><outerradius>auto</outerradius><innerradius>auto</innerradius></centeringring>
              <trapezoidfinset><name>Fins</name><axialoffset method="bottom">0.0</axialoffset>
                <material type="bulk" density="{RHO_GF}">Fiberglass</material>
                <fincount>3</fincount><thickness>{FT}</thickness><cant>0.0</cant>
                <rootchord>{ROOT}</rootchord><tipchord>{TIP}</tipchord><sweeplength>{SWEEP}</sweeplength>
                <height>{SPAN}</height></trapezoidfinset>
              <railbutton><name>Rail buttons</name><instancecount>2</instancecount>
                <axialoffset method="middle">0.0</axialoffset>
                <material type="bulk" density="1420.0">Delrin</material>
                <outerdiameter>0.0097</outerdiameter><height>0.0097</height></railbutton>
            </subcomponents>
          </bodytube>
          <transition>
            <name>Boat tail</name>
            <material type="bulk" density="{RHO_GF}">Fiberglass</material>
            <length>{LT}</length><thickness>{T}</thickness><shape>conical</shape>
            <foreradius>auto</foreradius><aftradius>{R_AFT}</aftradius>
          </transition>
        </subcomponents>
      </stage>
    </subcomponents>
  </rocket>
  <simulations>
    <simulation status="uptodate">
      <name>Competition</name>
      <conditions>
        <configid>c1</configid>
        <launchrodlength>5.2</launchrodlength>
        <launchrodangle>5.0</launchrodangle>
        <launchroddirection>0.0</launchroddirection>
        <windaverage>0.0</windaverage>
        <launchaltitude>1400.0</launchaltitude>
        <atmosphere model="isa"/>
      </conditions>
      <flightdata maxaltitude="3380.0" timetoapogee="24.9" maxmach="0.98" launchrodvelocity="31.0">
        <databranch name="Competition" types="Time,Altitude,Mass,CG location,CP location,Stability margin calibers">
          <datapoint>0,0,NaN,NaN,NaN,NaN</datapoint>
          <datapoint>0.01,0,19.69,1.773,1.987,1.36</datapoint>
        </databranch>
      </flightdata>
    </simulation>
  </simulations>
</openrocket>
"""


def _cone(rb, length):       # solid cone: volume, centroid from its apex
    return math.pi * rb * rb * length / 3, 0.75 * length


def _frustum(a, b, length):  # solid frustum radii a (fore), b (aft): volume, centroid from the fore end
    return math.pi * length / 3 * (a * a + a * b + b * b), length * (a * a + 2 * a * b + 3 * b * b) / (4 * (a * a + a * b + b * b))


def hand_parts():
    """(mass [kg], centroid from the tip [m]) of every part, by closed forms."""
    parts = {}
    beta = math.atan(R / LN)                          # nose half-angle; inner cone offset by T normal to the wall
    xa = T / math.sin(beta)
    vo, co = _cone(R, LN)
    vi, ci = _cone((LN - xa) * math.tan(beta), LN - xa)
    parts["nose"] = (RHO_GF * (vo - vi), (vo * co - vi * (xa + ci)) / (vo - vi))
    parts["body"] = (RHO_GF * math.pi * (R ** 2 - (R - T) ** 2) * LB, LN + LB / 2)
    k = (R_AFT - R) / LT
    d = T * math.sqrt(1 + k * k)
    v1, c1 = _frustum(R, R_AFT, LT)
    v2, c2 = _frustum(R - d, R_AFT - d, LT)
    parts["boattail"] = (RHO_GF * (v1 - v2), LN + LB + (v1 * c1 - v2 * c2) / (v1 - v2))
    parts["avionics"] = (2.5, LN + 0.05 + 0.1)
    parts["brake mechanism"] = (1.2, LN + 1.0 + 0.05)
    parts["main"] = (0.067 * math.pi * 2.0 ** 2 / 4 + 8 * 2.0 * 0.0018, LN + 0.3 + 0.125)
    parts["bulkhead"] = (0.25, LN + 0.6 + 0.005)
    parts["mount"] = (RHO_GF * math.pi * (MOUNT_R ** 2 - (MOUNT_R - MOUNT_T) ** 2) * MOUNT_L, LN + LB - MOUNT_L / 2)
    ring = RHO_PLY * math.pi * ((R - T) ** 2 - MOUNT_R ** 2) * 0.006
    parts["fore ring"] = (ring, LN + LB - 0.006 - 0.5 + 0.003)
    parts["aft ring"] = (ring, LN + LB - 0.006 - 0.05 + 0.003)
    poly = np.array([(0, 0), (SWEEP, SPAN), (SWEEP + TIP, SPAN), (ROOT, 0)])   # one fin, shoelace
    x, y = poly[:, 0], poly[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    area = 0.5 * cross.sum()
    cx = ((x + np.roll(x, -1)) * cross).sum() / (6 * area)
    parts["fins"] = (3 * RHO_GF * FT * abs(area), LN + LB - ROOT + cx)
    parts["buttons"] = (2 * 1420.0 * math.pi * 0.0097 ** 2 / 4 * 0.0097, LN + LB / 2)
    return parts


def hand_cp():
    """Barrowman's centre of pressure [m from the tip] at Mach 0, reference diameter 2R."""
    dref = 2 * R
    items = [(2.0, 2 / 3 * LN)]
    cn_bt = 2 * ((2 * R_AFT / dref) ** 2 - 1)
    ratio = R / R_AFT
    items.append((cn_bt, LN + LB + LT / 3 * (1 + (1 - ratio) / (1 - ratio ** 2))))
    lm = math.sqrt(SPAN ** 2 + (SWEEP + TIP / 2 - ROOT / 2) ** 2)
    cn_f = (1 + R / (SPAN + R)) * 4 * 3 * (SPAN / dref) ** 2 / (1 + math.sqrt(1 + (2 * lm / (ROOT + TIP)) ** 2))
    x_f = LN + LB - ROOT + SWEEP / 3 * (ROOT + 2 * TIP) / (ROOT + TIP) + \
        (ROOT + TIP - ROOT * TIP / (ROOT + TIP)) / 6
    items.append((cn_f, x_f))
    return sum(c * x for c, x in items) / sum(c for c, _ in items)


@pytest.fixture(params=["zip", "gzip", "xml"])
def design(tmp_path, request):
    p = tmp_path / "roro1_class.ork"
    if request.param == "zip":
        with zipfile.ZipFile(p, "w") as z:
            z.writestr("rocket.ork", ORK)
    elif request.param == "gzip":
        p.write_bytes(gzip.compress(ORK.encode()))
    else:
        p.write_text(ORK)
    return p


def test_mass_and_cg_by_hand(design):
    """Structure without motor: mass and CG against the closed forms (0.5 %); the override of the
    bulkhead is taken; shape, fins, boat-tail, nozzle and site as written."""
    imp = read_ork(design)
    hand = hand_parts()
    M = sum(m for m, _ in hand.values())
    X = sum(m * x for m, x in hand.values()) / M
    m = imp.sections["mass"]
    assert m["mass_kg"] == pytest.approx(M, rel=5e-3)
    assert m["cm_m"] == pytest.approx(X, rel=5e-3)
    s = imp.sections
    assert s["body"] == pytest.approx({"length_m": LN + LB + LT, "diameter_m": 2 * R})
    assert s["nose"] == {"shape": "cone", "length_m": LN}
    assert s["boattail"] == pytest.approx({"length_m": LT, "aft_diameter_m": 2 * R_AFT})
    f = s["fins"]
    assert (f["count"], f["root_chord_m"], f["tip_chord_m"], f["span_m"]) == (3, ROOT, TIP, SPAN)
    assert f["sweep_deg"] == pytest.approx(math.degrees(math.atan(SWEEP / SPAN)))
    assert f["position_m"] == pytest.approx(LN + LB - ROOT)
    assert s["motor"]["nozzle_position_m"] == pytest.approx(LN + LB + OVERHANG)
    assert s["site"] == pytest.approx({"elevation_m": 1400.0, "rail_length_m": 5.2, "rail_angle_deg": 85.0,
                                       "heading_deg": 0.0})
    assert s["launch_lug"] == {"height_m": 0.0097, "diameter_m": 0.0097, "count": 2}
    rows = {c: (st, d) for c, st, d in imp.rows}
    assert rows["Avionics bulkhead"][1].startswith("mass overridden 0.25 kg")
    assert imp.stored["motor_designation"] == "M2100G" and imp.stored["apogee_m"] == 3380.0
    assert (imp.stored["or_mass_kg"], imp.stored["or_margin_cal"]) == (19.69, 1.36)


@pytest.mark.parametrize("design", ["zip"], indirect=True)
def test_cli_import_writes_a_rocket_that_flies(tmp_path, design, capsys):
    """The CLI writes a rocket file that loads, resolves M2100G to the shipped .eng, prints the
    table and our figures beside the stored ones; margin against Barrowman by hand (0.1 cal)."""
    from apogee_ctl.cli.import_design import summary
    from apogee_ctl.logs.openrocket import read_ork as _read
    out = tmp_path / "imported.toml"
    assert main(["import", str(design), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    for s in ("mapped", "dropped", "air brakes", "static margin", "3380.0"):
        assert s in text
    cfg = load_rocket(out)
    assert cfg.motor_path().name == "AeroTech_M2100G.eng"
    rows = {k: (ours, theirs) for k, ours, theirs, _ in summary(out, _read(design))}
    hand = hand_parts()
    M = sum(m for m, _ in hand.values())
    X = sum(m * x for m, x in hand.values()) / M
    from apogee_ctl.model.motor import read_eng
    eng = read_eng(cfg.motor_path())
    x_motor = LN + LB + OVERHANG - eng.length_m / 2      # casing and grain both centred (the defaults)
    m_all = M + eng.total_mass_kg
    x_all = (M * X + eng.total_mass_kg * x_motor) / m_all
    assert rows["mass at lift-off"][0] == pytest.approx(m_all, rel=5e-3)
    assert rows["centre of mass"][0] == pytest.approx(x_all, rel=5e-3)
    assert rows["centre of pressure"][0] == pytest.approx(hand_cp(), abs=0.01)
    assert rows["static margin"][0] == pytest.approx((hand_cp() - x_all) / (2 * R), abs=0.1)
    assert main(["import", str(design), "-o", str(out)]) == 2          # exists without --force


def test_other_fin_shapes_are_approximated_with_a_warning(tmp_path):
    """An elliptical fin set becomes the trapezoid of the same root chord, span and area
    (pi c h / 4), named 'approximated' in the table."""
    text = ORK.replace("<trapezoidfinset>", "<ellipticalfinset>").replace("</trapezoidfinset>", "</ellipticalfinset>")
    p = tmp_path / "ell.ork"
    p.write_text(text)
    imp = read_ork(p)
    f = imp.sections["fins"]
    assert 0.5 * (f["root_chord_m"] + f["tip_chord_m"]) * f["span_m"] == pytest.approx(math.pi * ROOT * SPAN / 4)
    assert any(c == "Fins" and st == "approximated" and "elliptical" in d for c, st, d in imp.rows)


@pytest.mark.parametrize("edit, match", [
    (lambda s: s.replace("<openrocket", "<rocksim").replace("</openrocket>", "</rocksim>"), r"expected an <openrocket> document"),
    (lambda s: s.replace("<length>2.0</length>", "<length>two</length>"), r"<bodytube> 'Airframe': <length>: expected a number, found 'two'"),
    (lambda s: s.replace("M2100G", "Q9999X"), r"motor 'Q9999X' .*not among .*--motor FILE.eng"),
    (lambda s: s[:200], r"line \d+: not XML"),
])
def test_bad_designs_are_one_line_errors(tmp_path, edit, match, capsys):
    p = tmp_path / "bad.ork"
    p.write_text(edit(ORK))
    assert main(["import", str(p), "-o", str(tmp_path / "x.toml")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    import re
    assert re.search(match, err)


def test_shipped_design_is_this_one():
    """models/designs/roro1_class.ork (the README's import example) holds this test's design."""
    from conftest import MODELS
    with zipfile.ZipFile(MODELS / "designs" / "roro1_class.ork") as z:
        assert z.read("rocket.ork").decode() == ORK


def test_recovery_devices_and_their_events(tmp_path, capsys):
    """The design's main as OpenRocket writes a parachute (C_D 1.3, at apogee + 1.5 s), a streamer
    of 1.2 m x 0.1 m (C_D 0.5, at 300 m), a streamer with C_D 'auto' (dropped, said) and a device
    'never' deployed (dropped, said): [[recovery]] carries the two with the schema's keys."""
    import tomllib
    main_chute = ("<diameter>2.0</diameter>", "<cd>1.3</cd><deployevent>apogee</deployevent>"
                  "<deploydelay>1.5</deploydelay><diameter>2.0</diameter>")
    streamer = ('<streamer><name>Drogue streamer</name><axialoffset method="top">0.9</axialoffset>'
                '<material type="surface" density="0.05">Mylar</material><cd>0.5</cd>'
                '<deployevent>altitude</deployevent><deployaltitude>300</deployaltitude><deploydelay>0</deploydelay>'
                '<striplength>1.2</striplength><stripwidth>0.1</stripwidth></streamer>')
    auto = streamer.replace("Drogue streamer", "Auto streamer").replace("<cd>0.5</cd>", "<cd>auto</cd>")
    never = streamer.replace("Drogue streamer", "Spare").replace("altitude</deployevent>", "never</deployevent>")
    text = ORK.replace(*main_chute).replace("<bulkhead><name>Avionics bulkhead", streamer + auto + never +
                                            "<bulkhead><name>Avionics bulkhead")
    p = tmp_path / "rec.ork"
    p.write_text(text)
    out = tmp_path / "rec.toml"
    assert main(["import", str(p), "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "Auto streamer" in printed and "C_D 'auto'" in printed and "'never' is not expressible" in printed
    rec = tomllib.loads(out.read_text())["recovery"]
    assert rec == [{"name": "Main", "kind": "parachute", "cd": 1.3, "diameter_m": 2.0, "deploy": "apogee", "delay_s": 1.5},
                   {"name": "Drogue streamer", "kind": "streamer", "cd": 0.5, "area_m2": pytest.approx(0.12),
                    "deploy": "altitude", "altitude_m": 300.0, "delay_s": 0.0}]
    m = read_ork(p).sections["mass"]["mass_kg"]       # the streamers' mass: 3 x 0.05 kg/m^2 x 0.12 m^2
    assert m == pytest.approx(sum(x for x, _ in hand_parts().values()) + 3 * 0.05 * 0.12, rel=5e-3)
