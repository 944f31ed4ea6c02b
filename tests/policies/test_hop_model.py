"""Unit tests of the HOP network and policy API on random inputs (no dataset needed)."""

import json

import pytest
import torch
from hop_helpers import hop_config, random_batch
from lerobot.configs.types import FeatureType, PolicyFeature

from lerobot_hop.policies.hop.configuration_hop import HOPConfig
from lerobot_hop.policies.hop.modeling_hop import DepthEncoder, HOPPolicy


def make_policy(seed: int = 0, **overrides) -> HOPPolicy:
    torch.manual_seed(seed)
    return HOPPolicy(hop_config(**overrides)).eval()


def predict_all(policy: HOPPolicy, batch: dict, is_pad: torch.Tensor | None = None) -> torch.Tensor:
    actions, _ = policy.model(batch["observation.state"], batch["observation.pointcloud"], is_pad=is_pad)
    return actions


@pytest.mark.parametrize("t", [0, 7, 14])
def test_outputs_at_t_ignore_inputs_after_t(t):
    policy = make_policy()
    batch = random_batch()
    before = predict_all(policy, batch)
    changed = {key: value.clone() for key, value in batch.items()}
    changed["observation.state"][:, t + 1 :] = torch.randn_like(changed["observation.state"][:, t + 1 :])
    changed["observation.pointcloud"][:, t + 1 :] += 0.3
    after = predict_all(policy, changed)
    torch.testing.assert_close(after[:, : t + 1], before[:, : t + 1], rtol=0, atol=1e-5)
    # The perturbation is visible where it is allowed to be, so the check above is not vacuous.
    assert (after[:, t + 1 :] - before[:, t + 1 :]).abs().max() > 1e-3


def test_output_at_t_sees_state_and_object_at_t():
    policy = make_policy()
    batch = random_batch()
    before = predict_all(policy, batch)
    for key, delta in (("observation.state", 0.5), ("observation.pointcloud", 0.2)):
        changed = {k: v.clone() for k, v in batch.items()}
        changed[key][:, 5] += delta
        after = predict_all(policy, changed)
        torch.testing.assert_close(after[:, :5], before[:, :5], rtol=0, atol=1e-5)
        assert (after[:, 5] - before[:, 5]).abs().max() > 1e-3, key


def test_padded_steps_do_not_affect_loss():
    policy = make_policy()
    batch = random_batch(batch_size=3)
    n_pad = torch.tensor([0, 4, 11])
    is_pad = torch.arange(16)[None] < n_pad[:, None]
    batch["action_is_pad"] = is_pad
    batch["observation.state_is_pad"] = is_pad
    loss, _ = policy(batch)

    garbage = {k: v.clone() for k, v in batch.items()}
    for key in ("observation.state", "observation.pointcloud", "action"):
        noise = torch.randn_like(garbage[key]) * 10
        mask = is_pad.view(3, 16, *([1] * (garbage[key].dim() - 2)))
        garbage[key] = torch.where(mask, noise, garbage[key])
    loss_garbage, _ = policy(garbage)
    torch.testing.assert_close(loss_garbage, loss, rtol=0, atol=1e-6)

    # A padded window scores each sample exactly like its unpadded tail on its own.
    per_sample, _ = policy(batch, reduction="none")
    for i, pad in enumerate(n_pad.tolist()):
        tail = {k: v[i : i + 1, pad:] for k, v in batch.items() if not k.endswith("_is_pad")}
        tail_loss, _ = policy(tail)
        torch.testing.assert_close(per_sample[i], tail_loss, rtol=1e-5, atol=1e-6)


def test_select_action_matches_a_window_and_reset_clears_history():
    policy = make_policy()
    episode = random_batch(batch_size=1, steps=20)
    steps = [
        {k: episode[k][:, i] for k in ("observation.state", "observation.pointcloud")} for i in range(20)
    ]
    online = torch.stack([policy.select_action(step) for step in steps], dim=1)

    for i in (0, 3, 15, 19):  # short history (left-padded) and full 16-step windows
        start = max(0, i - 15)
        window = {k: episode[k][:, start : i + 1] for k in ("observation.state", "observation.pointcloud")}
        torch.testing.assert_close(policy.predict_action_chunk(window)[:, -1], online[:, i])

    policy.reset()
    torch.testing.assert_close(policy.select_action(steps[0]), online[:, 0])
    assert not torch.allclose(policy.select_action(steps[0]), online[:, 1], atol=1e-4)


def test_object_mask_changes_prediction_and_ignores_the_object(tmp_path):
    seen = make_policy(seed=0)
    masked = make_policy(seed=0, mask_object_observation=True)
    masked.load_state_dict(seen.state_dict())
    batch = random_batch()
    assert (predict_all(seen, batch) - predict_all(masked, batch)).abs().max() > 1e-3

    moved = {k: v.clone() for k, v in batch.items()}
    moved["observation.pointcloud"] += 0.25
    torch.testing.assert_close(predict_all(masked, moved), predict_all(masked, batch), rtol=0, atol=0)

    masked.save_pretrained(tmp_path)
    assert json.loads((tmp_path / "config.json").read_text())["mask_object_observation"] is True
    reloaded = HOPPolicy.from_pretrained(tmp_path)
    assert reloaded.config.mask_object_observation is True
    torch.testing.assert_close(predict_all(reloaded, moved), predict_all(masked, batch), rtol=0, atol=0)


def test_action_mean_and_embedding_for_ppo():
    policy = make_policy()
    batch = random_batch()
    mean, embedding = policy.action_mean_and_embedding(batch)
    assert mean.shape == (2, 23) and embedding.shape == (2, policy.config.dim_model)
    torch.testing.assert_close(mean, predict_all(policy, batch)[:, -1])
    # The embedding is the current step's object encoding: it moves with the point cloud.
    moved = {k: v.clone() for k, v in batch.items()}
    moved["observation.pointcloud"][:, -1] += 0.1
    assert (policy.action_mean_and_embedding(moved)[1] - embedding).abs().max() > 1e-4
    (mean.sum() + embedding.sum()).backward()
    assert policy.model.object_encoder.mlp[0].weight.grad.abs().sum() > 0


def test_training_noise_only_in_training_mode():
    policy = make_policy()
    batch = random_batch()
    eval_a, eval_b = policy(batch)[0], policy(batch)[0]
    assert eval_a == eval_b
    policy.train()
    assert policy(batch)[0] != policy(batch)[0]


@pytest.mark.parametrize(
    ("pooling", "norm"), [("mean", "none"), ("spatial_softmax", "none"), ("spatial_softmax", "group")]
)
def test_depth_variant_trains_and_is_causal(pooling, norm):
    config = HOPConfig(device="cpu", depth_pooling=pooling, depth_norm=norm)
    config.input_features = {
        "observation.state": PolicyFeature(FeatureType.STATE, (23,)),
        "observation.images.depth": PolicyFeature(FeatureType.VISUAL, (1, 48, 48)),
    }
    config.output_features = {"action": PolicyFeature(FeatureType.ACTION, (23,))}
    torch.manual_seed(0)
    policy = HOPPolicy(config)
    assert policy.config.object_feature_key == "observation.images.depth"
    batch = {
        "observation.state": torch.rand(2, 16, 23),
        "observation.images.depth": torch.rand(2, 16, 1, 48, 48),
        "action": torch.rand(2, 16, 23),
    }
    loss, _ = policy(batch)
    loss.backward()
    assert torch.isfinite(loss)
    policy.eval()
    before, _ = policy.model(batch["observation.state"], batch["observation.images.depth"])
    batch["observation.images.depth"][:, 9:] = 0
    after, _ = policy.model(batch["observation.state"], batch["observation.images.depth"])
    torch.testing.assert_close(after[:, :9], before[:, :9], rtol=0, atol=1e-5)
    assert (after[:, 9:] - before[:, 9:]).abs().max() > 1e-4
    # Closed loop with unbatched depth images (a single env): the cached history gives the window's action.
    steps = [{k: batch[k][0, i] for k in ("observation.state", "observation.images.depth")} for i in range(3)]
    for step in steps:
        step["observation.state"] = step["observation.state"][None]
        online = policy.select_action(step)
    window = {k: batch[k][:1, :3] for k in ("observation.state", "observation.images.depth")}
    torch.testing.assert_close(online, policy.predict_action_chunk(window)[:, -1])


def test_depth_downsample_is_the_cnn_on_the_area_averaged_image():
    torch.manual_seed(0)
    full, pooled = DepthEncoder(1, [8, 16], 32), DepthEncoder(1, [8, 16], 32, downsample=2)
    pooled.load_state_dict(full.state_dict())  # same parameters: the pooling has none
    images = torch.rand(3, 5, 1, 32, 32)
    expected = full(images.unflatten(-1, (16, 2)).unflatten(-3, (16, 2)).mean(dim=(-3, -1)))
    torch.testing.assert_close(pooled(images), expected)
    assert pooled(images).shape == (3, 5, 32)


def blob_images(
    n: int, generator: torch.Generator, level: float = 0.0, object_level: float = 1.0
) -> tuple[torch.Tensor, torch.Tensor]:
    """(n, 1, 32, 32) frames at `level`, each with a 6x6 square at `object_level` at a random place,
    and that place in [-1, 1]."""
    corners = torch.randint(0, 27, (n, 2), generator=generator)
    images = torch.full((n, 1, 32, 32), level)
    for image, (row, col) in zip(images, corners.tolist(), strict=True):
        image[0, row : row + 6, col : col + 6] = object_level
    return images, (corners.float() + 2.5) / 15.5 - 1.0


def where_error(pooling: str, norm: str = "none", level: float = 0.0, object_level: float = 1.0) -> float:
    """Mean absolute error of a depth encoder + linear head trained to say where the square is."""
    generator = torch.Generator().manual_seed(0)
    torch.manual_seed(0)
    encoder = DepthEncoder(1, [8, 16], 16, pooling=pooling, image_size=(32, 32), keypoints=8, norm=norm)
    head = torch.nn.Linear(16, 2)
    optimizer = torch.optim.Adam([*encoder.parameters(), *head.parameters()], lr=3e-3)
    for _ in range(150):
        images, where = blob_images(64, generator, level, object_level)
        loss = torch.nn.functional.mse_loss(head(encoder(images)), where)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    images, where = blob_images(256, generator, level, object_level)
    with torch.no_grad():
        return float((head(encoder(images)) - where).abs().mean())


def test_spatial_softmax_depth_pooling_learns_where_the_object_is():
    """The reason for the option: a global mean of a convolution's map hardly tells where a small
    object is (guessing the middle errs by 0.5), the expected positions of learned maps do."""
    assert where_error("spatial_softmax") < 0.1 < 0.3 < where_error("mean")


def test_group_norm_finds_a_faint_object_on_a_constant_table():
    """The reason for `depth_norm="group"`: a task's depth frame is a table at one level with the
    object a few hundredths nearer; unnormalised, the keypoints do not find it, normalised they do."""
    faint = {"level": 0.85, "object_level": 0.80}
    assert (
        where_error("spatial_softmax", "group", **faint) < 0.1 < 0.3 < where_error("spatial_softmax", **faint)
    )


def test_missing_object_observation_is_rejected():
    config = HOPConfig(device="cpu")
    config.input_features = {"observation.state": PolicyFeature(FeatureType.STATE, (23,))}
    config.output_features = {"action": PolicyFeature(FeatureType.ACTION, (23,))}
    with pytest.raises(ValueError, match=r"observation\.pointcloud"):
        HOPPolicy(config)


def test_policy_accepts_the_project_feature_contract():
    from lerobot.utils.feature_utils import dataset_to_policy_features

    from lerobot_hop import features

    policy_features = dataset_to_policy_features(features.dataset_features())
    config = HOPConfig(device="cpu")
    config.output_features = {k: v for k, v in policy_features.items() if v.type is FeatureType.ACTION}
    config.input_features = {k: v for k, v in policy_features.items() if k not in config.output_features}
    policy = HOPPolicy(config)
    assert policy.config.object_feature_key == features.POINTCLOUD
    assert len(config.observation_delta_indices) == features.CONTEXT_STEPS


def test_pointnet_equals_the_plain_max_pool_in_value_and_gradient():
    """The encoder moves the last bias and ELU after the max-pool; it must stay mlp(points).amax(-2)."""
    from lerobot_hop.policies.hop.modeling_hop import PointNetEncoder

    torch.manual_seed(0)
    encoder = PointNetEncoder([64, 64], 192)
    torch.nn.init.normal_(encoder.mlp[-2].bias, std=0.5)  # a bias that matters, unlike the zero init
    points = torch.randn(3, 5, 100, 3)
    grads = []
    for fn in (encoder, lambda p: encoder.mlp(p).amax(dim=-2)):
        encoder.zero_grad()
        out = fn(points)
        (out * torch.linspace(-1, 1, out.numel()).view_as(out)).sum().backward()
        grads.append((out.detach(), [p.grad.clone() for p in encoder.parameters()]))
    (fast, fast_grads), (plain, plain_grads) = grads
    torch.testing.assert_close(fast, plain, rtol=1e-5, atol=1e-6)
    for fast_grad, plain_grad in zip(fast_grads, plain_grads, strict=True):
        assert plain_grad.abs().max() > 0
        torch.testing.assert_close(fast_grad, plain_grad, rtol=1e-4, atol=1e-6)


def test_select_action_equals_the_full_window_recomputation(monkeypatch):
    """Cached step tokens + last-token decoding give the actions that select_action gave when it
    re-encoded the whole left-padded, masked 16-step window with the plain PointNet every call."""
    from lerobot_hop.policies.hop.modeling_hop import PointNetEncoder

    policy = make_policy()
    episode = random_batch(batch_size=2, steps=24, seed=3)
    keys = ("observation.state", "observation.pointcloud")
    cached = torch.stack([policy.select_action({k: episode[k][:, i] for k in keys}) for i in range(24)], 1)

    monkeypatch.setattr(PointNetEncoder, "forward", lambda self, points: self.mlp(points).amax(dim=-2))
    for i in range(24):
        start = max(0, i - 15)
        n_pad = 16 - (i + 1 - start)
        window = {k: episode[k][:, start : i + 1] for k in keys}
        window = {k: torch.cat([v[:, :1]] * n_pad + [v], dim=1) for k, v in window.items()}
        is_pad = (torch.arange(16) < n_pad).expand(2, 16)
        full, _ = policy.model(window["observation.state"], window["observation.pointcloud"], is_pad=is_pad)
        torch.testing.assert_close(cached[:, i], full[:, -1], rtol=1e-4, atol=1e-5)
