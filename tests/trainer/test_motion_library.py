import pytest
import torch

from trainer.motion_library import MotionLibrary, SegmentSampler

from .conftest import standing_clip, swaying_clip


def test_library_packs_clips_at_control_rate():
    a = standing_clip(2.0)
    b = swaying_clip(2.0).resample(30)  # resampled back to 50 fps on load
    lib = MotionLibrary([a, b])
    assert lib.num_clips == 2
    assert lib.length.tolist()[0] == 100
    assert abs(lib.length.tolist()[1] - 100) <= 1
    f = lib.frames(torch.tensor([0, 1]), torch.tensor([10, 10_000]))  # past the end: clamped
    torch.testing.assert_close(f.joint_pos[0], torch.tensor(a.joint_pos[10], dtype=torch.float32))
    assert f.body_pos_w.shape == (2, 30, 3)


def test_sampler_favours_failing_segments():
    lib = MotionLibrary([standing_clip(4.0), swaying_clip(4.0)])
    g = torch.Generator().manual_seed(0)
    s = SegmentSampler(lib, bin_frames=50, uniform=0.1, decay=0.0, generator=g)
    assert len(s.failure) == 8
    clip, frame, seg = s.sample(1000)
    assert ((frame >= 0) & (frame < lib.length[clip])).all()
    assert (s.bin_index[seg] * 50 <= frame).all()
    # episodes that started in segment 5 (clip 1) all failed, everything else succeeded
    assert s.summary() == {"sampler/mean_failure": 0.0, "sampler/top_decile_share": 0.125}  # uniform: 1 of 8
    s.update(torch.arange(8), torch.tensor([False] * 5 + [True] + [False] * 2))
    assert s.summary()["sampler/mean_failure"] == 1 / 8
    assert s.summary()["sampler/top_decile_share"] == pytest.approx(0.9 + 0.1 / 8)
    p = s.probabilities()
    assert p[5] > 0.9 and torch.isclose(p.sum(), torch.tensor(1.0))
    clip, _, seg = s.sample(2000)
    assert (seg == 5).float().mean() > 0.85
    assert (clip == 1).float().mean() > 0.85


def test_a_rarely_visited_failing_segment_is_not_shrunk_toward_zero():
    lib = MotionLibrary([standing_clip(4.0), swaying_clip(4.0)])
    s = SegmentSampler(lib, bin_frames=50, uniform=0.1, decay=0.99, generator=torch.Generator().manual_seed(0))
    for _ in range(200):  # segment 1 is drawn often and fails a quarter of the time
        s.update(torch.tensor([1, 1, 1, 1]), torch.tensor([True, False, False, False]))
    s.update(torch.tensor([0, 2]), torch.tensor([True, False]))  # segment 0: one visit, failed; 2: one, succeeded
    est = s.estimates()
    assert est[0] == pytest.approx(1.0) and est[2] == pytest.approx(0.0) and est[1] == pytest.approx(0.25)
    unvisited = est[3:]  # the visited segments' mean
    torch.testing.assert_close(unvisited, torch.full_like(unvisited, (1.0 + 0.25 + 0.0) / 3))
    p = s.probabilities()
    assert p[0] > p[1] > p[2]  # without the correction segment 0 (EMA 0.01) would sit far below segment 1
    assert s.summary()["sampler/mean_failure"] == pytest.approx(float(est.mean()))
    # a state saved before the correction (no weights) is dropped: the sampler starts afresh
    old = SegmentSampler(lib, bin_frames=50, uniform=0.1, decay=0.99, generator=torch.Generator())
    old.load_state_dict({"failure": torch.linspace(0, 0.7, 8)})
    assert (old.estimates() == 0).all() and (old.weight == 0).all()
    again = SegmentSampler(lib, bin_frames=50, uniform=0.1, decay=0.99, generator=torch.Generator())
    again.load_state_dict(s.state_dict())
    torch.testing.assert_close(again.estimates(), est)


def test_a_sampling_power_concentrates_draws_on_the_most_failing_segments():
    lib = MotionLibrary([standing_clip(4.0), swaying_clip(4.0)])
    segments = torch.tensor([0, 0, 1, 1, 2, 3, 4, 5, 6, 7])
    failed = torch.tensor([True, True, True] + [False] * 7)  # segment 0 fails always, 1 half the time, the rest never

    def sampler(power):
        s = SegmentSampler(lib, 50, uniform=0.0, decay=0.0, generator=torch.Generator().manual_seed(0), power=power)
        s.update(segments, failed)
        return s

    flat, sharp = sampler(1.0), sampler(3.0)
    torch.testing.assert_close(flat.estimates(), sharp.estimates())  # the power changes the draws, not the rates
    p1, p3 = flat.probabilities(), sharp.probabilities()
    assert p1[0] / p1[1] == pytest.approx(2.0) and p3[0] / p3[1] == pytest.approx(8.0)
    assert torch.isclose(p3.sum(), torch.tensor(1.0)) and (p3[2:] == 0).all()
    _, _, seg = sharp.sample(2000)
    assert (seg == 0).float().mean() > 0.8
    with pytest.raises(ValueError, match="power"):
        SegmentSampler(lib, 50, uniform=0.1, decay=0.0, generator=torch.Generator(), power=0.0)
