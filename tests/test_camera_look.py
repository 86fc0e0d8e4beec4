"""The camera's own look in the sensor model: vignetting, the colour filter array and its
demosaicing, the fixed pattern (PRNU, DSNU, hot pixels) and the photon count that follows the
exposure time (pipeline/imaging.py). Pure NumPy on synthetic radiance: no Blender."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.camera import intrinsics
from pipeline.config import load_config
from pipeline.imaging import (
    demosaic,
    develop,
    digitise,
    fixed_pattern,
    olpf_kernel,
    optical_lowpass,
    srgb_encode,
    vignetting,
)

W, H = 320, 180


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.fixture(scope="module")
def K(cfg):
    return intrinsics(cfg.camera, W, H).K


def plain(cfg, **kw):
    """The sensor model with the look and the noise off (each test turns on what it studies)."""
    off = dict(enabled=True, color_filter="rgb", white_balance="none", vignetting_cos4=False,
               vignetting_mechanical_depth=0.0, prnu_pct=0.0, dsnu_e=0.0, dark_current_e_s=0.0,
               hot_pixel_fraction=0.0, shot_noise=False, read_noise_e=0.0, olpf_px=0.0)  # fmt: skip
    return dataclasses.replace(cfg.imaging, **{**off, **kw})


def to_linear(code: np.ndarray, bits: int = 8) -> np.ndarray:
    """The inverse of the sRGB encoding of ``code``."""
    x = code.astype(np.float64) / (2**bits - 1)
    return np.where(x <= 0.04045, x / 12.92, ((x + 0.055) / 1.055) ** 2.4)


def test_vignetting_is_cos4_of_the_ray_and_the_mechanical_fall_off(cfg, K):
    im = plain(cfg, vignetting_cos4=True)
    v = vignetting(im, K, W, H)
    x = (np.array([0, W - 1]) - K[0, 2]) / K[0, 0]
    y = (np.array([0, H - 1]) - K[1, 2]) / K[1, 1]
    assert v[0, 0] == pytest.approx(1 / (1 + x[0] ** 2 + y[0] ** 2) ** 2, rel=1e-12)
    assert v.max() == pytest.approx(1.0, abs=1e-4) and 0.66 < v[0, 0] < 0.70  # 36 / 45 mm
    mech = plain(cfg, vignetting_mechanical_start=0.5, vignetting_mechanical_depth=0.3)
    m = vignetting(mech, K, W, H)
    rho = np.hypot(*np.meshgrid(np.arange(W) - K[0, 2], np.arange(H) - K[1, 2]))
    rho /= np.hypot(W / 2, H / 2)
    assert np.all(m[rho <= 0.5] == 1.0) and m[0, 0] == pytest.approx(0.7, abs=0.01)
    assert np.all(np.diff(m[H // 2, W // 2 :]) <= 0)  # falls off monotonically outwards
    # developed, a flat field shows the fall-off (16 bits: no visible quantisation)
    flat = np.full((H, W, 3), 0.5)
    out = develop(dataclasses.replace(im, output_bits=16, adc_bits=16, exposure="fixed"), flat,
                  np.random.default_rng(0), exposure_s=0.002, K=K)[0]  # fmt: skip
    ratio = to_linear(out[..., 1], 16) / to_linear(out[H // 2, W // 2, 1], 16)
    assert np.abs(ratio - v / v[H // 2, W // 2]).max() < 2e-3


@pytest.mark.parametrize("method", ["bilinear", "edge_aware"])
def test_the_bayer_mosaic_keeps_each_colour_and_its_edges(cfg, K, method):
    im = plain(cfg, color_filter="rggb", demosaic=method, exposure="fixed", adc_bits=16)
    colour = np.array([0.6, 0.25, 0.05])  # an orange: R, G and B told apart
    flat = np.broadcast_to(colour, (H, W, 3)).copy()
    raw, _ = digitise(im, flat, np.random.default_rng(0), exposure_s=0.002, K=K)
    assert raw.shape == (H, W, 1)
    dn = raw[..., 0] - im.dark_offset_dn
    red, blue = dn[0::2, 0::2], dn[1::2, 1::2]  # RGGB: R at (0, 0), B at (1, 1)
    assert red.mean() / blue.mean() == pytest.approx(0.6 / 0.05, rel=1e-3)
    assert dn[0::2, 1::2].mean() == pytest.approx(dn[1::2, 0::2].mean())  # the two greens
    out = develop(im, flat, np.random.default_rng(0), exposure_s=0.002, K=K)[0]
    inner = to_linear(out[2:-2, 2:-2])
    assert np.abs(inner - colour).max() < 0.01  # the colour back (not R and B swapped)
    # a vertical black/white edge: demosaicing keeps it within two pixels, colourless far off
    step = np.zeros((H, W, 3))
    step[:, W // 2 :] = 0.8
    img = to_linear(develop(im, step, np.random.default_rng(0), exposure_s=0.002, K=K)[0])
    row = img[H // 2]
    assert np.abs(row[: W // 2 - 2]).max() < 0.01 and np.abs(row[W // 2 + 2 :] - 0.8).max() < 0.01
    chroma = np.abs(img[..., 0] - img[..., 2])
    assert chroma[:, : W // 2 - 2].max() < 0.01 and chroma[:, W // 2 + 2 :].max() < 0.01


@pytest.mark.parametrize("d", [0.3, 0.75, 1.0, 1.6, 2.0])
def test_the_optical_lowpass_filter_spreads_a_point_over_four_spots_without_moving_it(d):
    k = olpf_kernel(d)
    x = np.arange(len(k)) - len(k) // 2
    assert len(k) % 2 == 1 and k.sum() == pytest.approx(1.0, abs=1e-15) and np.all(k >= 0)
    assert np.allclose(k, k[::-1]) and (k * x).sum() == pytest.approx(0.0, abs=1e-15)
    # each axis: two half spots at ±d/2, linearly spread: its variance is (d/2)² + the spread's
    half = d / 2
    frac = half - np.floor(half)
    assert (k * x**2).sum() == pytest.approx(half**2 + frac * (1 - frac), abs=1e-12)
    # a point (a hot pixel of radiance) keeps its total and its centroid in 2-D
    im = dataclasses.replace(load_config().imaging, olpf_px=d)
    point = np.zeros((21, 21, 1))
    point[10, 10] = 1.0
    out = optical_lowpass(im, point)[..., 0]
    yy, xx = np.mgrid[:21, :21]
    assert out.sum() == pytest.approx(1.0) and (out * xx).sum() == pytest.approx(10.0)
    assert (out * yy).sum() == pytest.approx(10.0)


def test_the_optical_lowpass_filter_takes_out_the_false_colour_of_pixel_sized_detail(cfg, K):
    # grey speckle at the pixel's scale (the asphalt's aggregate at 3 m): the Bayer mosaic
    # aliases it into colour; the one-pixel OLPF removes the grid's Nyquist frequency first
    grey = np.random.default_rng(3).uniform(0.05, 0.6, (H, W, 1)).repeat(3, axis=2)
    chroma = {}
    for d in (0.0, 1.0):
        im = plain(cfg, color_filter="rggb", exposure="fixed", adc_bits=16, output_bits=16,
                   olpf_px=d)  # fmt: skip
        img = to_linear(develop(im, grey, np.random.default_rng(0), exposure_s=0.002, K=K)[0], 16)
        inner = img[4:-4, 4:-4]
        chroma[d] = np.sqrt(((inner - inner.mean(axis=2, keepdims=True)) ** 2).mean())
    assert chroma[1.0] < 0.35 * chroma[0.0]
    # ...and keeps a sharp edge where it was: a step's 50 % crossing stays between its pixels
    im = plain(cfg, olpf_px=1.0)
    step = np.zeros((H, W, 3))
    step[:, W // 2 :] = 0.8
    row = optical_lowpass(im, step)[H // 2, :, 1]
    assert row[W // 2 - 1] == pytest.approx(0.2) and row[W // 2] == pytest.approx(0.6)
    assert row[W // 2 - 2] == 0.0 and row[W // 2 + 1] == pytest.approx(0.8)


def test_a_mono_sensor_collects_all_the_light_and_is_grey(cfg, K):
    grey = np.full((H, W, 3), 0.2)
    colour = plain(cfg, exposure="manual")
    mono = plain(cfg, exposure="manual", color_filter="mono")
    dn_c = digitise(colour, grey, np.random.default_rng(0), exposure_s=0.002, K=K)[0]
    dn_m = digitise(mono, grey, np.random.default_rng(0), exposure_s=0.002, K=K)[0]
    assert dn_m.shape == (H, W, 1)
    signal = (dn_m - mono.dark_offset_dn).mean() / (dn_c[..., 1] - colour.dark_offset_dn).mean()
    assert signal == pytest.approx(3.0, rel=1e-3)  # three colour channels' light on one pixel
    out = develop(mono, np.random.default_rng(1).uniform(0, 0.3, (H, W, 3)),
                  np.random.default_rng(0), exposure_s=0.002, K=K)[0]  # fmt: skip
    assert np.array_equal(out[..., 0], out[..., 1]) and np.array_equal(out[..., 1], out[..., 2])


def test_the_photon_count_follows_the_exposure_time(cfg, K):
    # auto exposure at 2 and 8 ms of the same dim scene: the same brightness, and the 8 ms frame
    # four times the electrons (its gain a quarter, its shot-noise variance a quarter)
    im = plain(cfg, shot_noise=True, read_noise_e=2.5)
    dim = np.full((H, W, 3), 0.02)  # a twentieth of the default world's white print
    frames = {}
    for t in (0.002, 0.008):
        a, e = develop(im, dim, np.random.default_rng(1), exposure_s=t, K=K)
        b, _ = develop(im, dim, np.random.default_rng(2), exposure_s=t, K=K)
        frames[t] = (to_linear(a[..., 1]), to_linear(b[..., 1]), e)
    (a2, b2, e2), (a8, b8, e8) = frames[0.002], frames[0.008]
    assert e2.gain == pytest.approx(4 * e8.gain, rel=1e-9) and e8.gain > 1
    assert e2.iso(im) == pytest.approx(e2.gain * im.base_iso)
    assert a2.mean() == pytest.approx(a8.mean(), rel=0.02)
    var2, var8 = np.var(a2 - b2), np.var(a8 - b8)
    assert 3.0 < var2 / var8 < 4.5  # shot noise ∝ 1/electrons (read noise a little on top)
    # in the default world's sun at base gain an 8 ms exposure is too long: the whites clip
    sun = np.full((H, W, 3), 0.85)
    dn, e = digitise(im, sun, np.random.default_rng(1), exposure_s=0.008, K=K)
    assert e.gain == 1.0 and np.all(dn == 2**im.adc_bits - 1)
    code, e = develop(im, sun, np.random.default_rng(1), exposure_s=0.002, K=K)
    assert 1.0 < e.gain < 1.5 and 200 < np.median(code) < 250  # ISO 125: the default's design
    # manual keeps its ISO whatever the light; fixed keeps its mapping whatever the time
    man = plain(cfg, exposure="manual", iso=400.0)
    assert digitise(man, dim, np.random.default_rng(0), exposure_s=0.002, K=K)[1].gain == 4.0
    fixed = plain(cfg, exposure="fixed", adc_bits=16, target_fraction=1.0, reference_radiance=1.0)
    a = develop(fixed, dim, np.random.default_rng(0), exposure_s=0.002, K=K)[0]
    b = develop(fixed, dim, np.random.default_rng(0), exposure_s=0.008, K=K)[0]
    assert np.array_equal(a, b)
    ref = np.round(srgb_encode(dim) * 255)
    assert np.abs(a - ref).max() <= 1


def test_the_fixed_pattern_is_the_camera_units_and_measures_as_configured(cfg, K):
    im = plain(cfg, exposure="manual", adc_bits=16, prnu_pct=0.6, dsnu_e=1.5,
               hot_pixel_fraction=5e-4, hot_pixel_e_s=2e5, shot_noise=True,
               read_noise_e=2.5)  # fmt: skip
    # EMVA 1288 §8: average frames to remove the temporal noise, the spatial spread remains
    flat = np.full((H, W, 3), 0.5)
    n = 16
    mean = np.mean([digitise(im, flat, np.random.default_rng(s), exposure_s=0.002, K=K)[0]
                    for s in range(n)], axis=0)  # fmt: skip
    _, e = digitise(im, flat, np.random.default_rng(0), exposure_s=0.002, K=K)
    hot = fixed_pattern(im, H, W, 3)[2] > 0
    signal = mean[~hot] - im.dark_offset_dn
    temporal = np.sqrt(
        0.5 * 0.002 * im.electrons_per_radiance_s * e.system_gain_dn_per_e**2 / n
    )  # the mean's noise
    spatial = np.sqrt(max(np.var(signal) - temporal**2, 0.0)) / signal.mean()
    assert spatial == pytest.approx(0.006, rel=0.1)
    dark = np.mean([digitise(im, np.zeros((H, W, 3)), np.random.default_rng(s), exposure_s=0.002,
                             K=K)[0] for s in range(n)], axis=0)  # fmt: skip
    dark_e = (dark[~hot] - im.dark_offset_dn) / e.system_gain_dn_per_e
    dsnu = np.sqrt(max(np.var(dark_e) - 2.5**2 / n, 0.0))
    assert dsnu == pytest.approx(1.5, rel=0.1)
    assert hot.sum() == pytest.approx(5e-4 * H * W * 3, rel=0.25)
    assert np.all((dark[hot] - im.dark_offset_dn) / e.system_gain_dn_per_e > 300)  # 400 e-
    # the same camera in another run (another frame stream): the same hot pixels; another unit
    # (sensor_seed): others
    assert np.array_equal(hot, fixed_pattern(dataclasses.replace(im, prnu_pct=0.1), H, W, 3)[2] > 0)
    other = fixed_pattern(dataclasses.replace(im, sensor_seed=im.sensor_seed + 1), H, W, 3)[2] > 0
    assert (hot & other).sum() < 0.1 * hot.sum()


def test_each_camera_of_a_rig_is_a_unit_of_its_own(cfg):
    from pipeline.imaging import camera_unit

    assert camera_unit(cfg.imaging, 0) is cfg.imaging  # cam0 as before there were more
    seeds = {camera_unit(cfg.imaging, k).sensor_seed for k in range(1, 4)}
    assert len(seeds) == 3 and not seeds & set(range(0, 100))  # not another flight's cam0
    a = fixed_pattern(camera_unit(cfg.imaging, 1), H, W, 3)[0]
    b = fixed_pattern(cfg.imaging, H, W, 3)[0]
    assert abs(np.corrcoef(a.ravel(), b.ravel())[0, 1]) < 0.02  # independent PRNU


def test_the_default_camera_has_its_look_on(cfg, K):
    # configs/default.yaml: an RGGB colour camera, cos^4 vignetting, the IMX264's fixed pattern
    im = cfg.imaging
    assert im.enabled and im.color_filter == "rggb" and im.vignetting_cos4
    assert im.prnu_pct > 0 and im.dsnu_e > 0 and im.hot_pixel_fraction > 0 and im.olpf_px == 1.0
    raw = np.zeros((H, W, 1))
    raw[0::2, 0::2] = 1000.0  # only the red sites lit
    rgb = demosaic(im, raw)
    assert rgb[H // 2, W // 2, 0] > 900 and rgb[H // 2, W // 2, 2] < 100


def test_white_balance_makes_the_print_neutral_under_a_blue_sky(cfg, K):
    # sky light alone: everything bluish; the brightest pixels (a white print) are made grey,
    # a grey ground stays in proportion; with none the cast stays
    sky = np.array([0.55, 0.75, 1.0])
    scene = np.broadcast_to(0.1 * sky, (H, W, 3)).copy()  # grey ground under a blue sky
    scene[60:120, 100:220] = 0.8 * sky  # the white print
    im = plain(cfg, exposure="fixed", adc_bits=16, output_bits=16, white_balance="white_patch")
    out = to_linear(develop(im, scene, np.random.default_rng(0), exposure_s=0.002, K=K)[0], 16)
    white, ground = out[90, 160], out[10, 10]
    assert np.ptp(white) / white.mean() < 0.01 and np.ptp(ground) / ground.mean() < 0.01
    assert white.mean() / ground.mean() == pytest.approx(8.0, rel=0.02)
    none = dataclasses.replace(im, white_balance="none")
    cast = to_linear(develop(none, scene, np.random.default_rng(0), exposure_s=0.002, K=K)[0], 16)
    assert cast[90, 160, 2] / cast[90, 160, 0] == pytest.approx(1.0 / 0.55, rel=0.01)
    # in the default sun the print is white already: the gains stay near 1 (tested on RGGB)
    rggb = dataclasses.replace(im, color_filter="rggb")
    sun = np.broadcast_to(np.array([0.8, 0.8, 0.8]), (H, W, 3)).copy()
    img = to_linear(develop(rggb, sun, np.random.default_rng(0), exposure_s=0.002, K=K)[0], 16)
    assert np.abs(img[2:-2, 2:-2] - 0.8).max() < 0.01


def test_white_balance_of_a_noisy_frame_has_no_cast(cfg, K):
    # at ISO ≈ 2000 the brightest single pixels are those whose green came out high; the
    # white patch is chosen on a local mean, so the grey print stays grey (within 2 %; chosen
    # pixel by pixel it came out 7.7 % magenta)
    im = dataclasses.replace(cfg.imaging, electrons_per_radiance_s=3.0e5, vignetting_cos4=False)
    scene = np.full((H, W, 3), 0.08)
    scene[50:130, 80:240] = 0.74
    out, e = develop(im, scene, np.random.default_rng(0), exposure_s=0.002, K=K)
    mean = to_linear(out[60:120, 100:220]).reshape(-1, 3).mean(axis=0)
    assert e.iso(im) > 1500 and np.ptp(mean) / mean.mean() < 0.02, mean


def test_auto_exposure_time_follows_the_light_and_the_blur_is_rendered_with_it(tmp_path):
    """``exposure_time: auto``: the time that fills the well to the target with the print's
    white at the base gain (inverse to the light), at most ``max_exposure_s`` indoors; the
    render plan blurs each frame over that time and records it (develop's photon count)."""
    from pipeline.files.renderplan import plan_render, write_pose_run
    from pipeline.imaging import auto_exposure_time_s
    from pipeline.vision.ideal import scene_radiance

    def auto(**world):
        c = load_config(overrides={"imaging": {"exposure_time": "auto"}, "world": world})
        return c, auto_exposure_time_s(c.imaging, scene_radiance(c.board, c.world)[1])

    day, t_day = auto()
    i = day.imaging
    white = scene_radiance(day.board, day.world)[1]
    assert t_day == pytest.approx(i.target_fraction * i.full_well_e
                                  / (i.electrons_per_radiance_s * white))  # fmt: skip
    assert 1e-3 < t_day < 5e-3  # a sunny day's few milliseconds
    low, t_low = auto(sun_elevation_deg=20.0)
    ratio = white / scene_radiance(low.board, low.world)[1]
    assert t_low == pytest.approx(t_day * ratio) and t_low > 2 * t_day
    hall, t_hall = auto(lighting="indoor")
    assert t_hall == hall.imaging.max_exposure_s  # the light wants 10 x more: the gain adds it

    poses = np.array([[0.0, 0.0, 3.0]] * 3), np.array([[1.0, 0.0, 0.0, 0.0]] * 3)
    write_pose_run(tmp_path / "hall", hall, *poses, cycles_seed=1)
    plan = plan_render(tmp_path / "hall", "fast", threads=1)
    assert plan.preset.shutter_s == t_hall and plan.record["preset"]["shutter_s"] == t_hall
    taus = [tau for tau, _ in plan.frames[0].exposure_keys]
    assert max(taus) - min(taus) == pytest.approx(t_hall + hall.camera.readout_ms * 1e-3)
    write_pose_run(tmp_path / "preset", load_config(), *poses, cycles_seed=1)
    assert plan_render(tmp_path / "preset", "fast", threads=1).preset.shutter_s == 0.002
