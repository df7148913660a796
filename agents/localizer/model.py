"""The learned localizer: scores every viewpoint of a house as where the navigator is, from the dialog.

A small graph network over the house (DialNav's guide, after "Where Are You?", Hahn et al. 2020), as
nanoGPT writes models: a config dataclass, ``forward(batch, targets=None)`` with shape comments, and
``save_pretrained`` / ``from_pretrained`` (safetensors). For each viewpoint ``i`` of a batch of
``locate`` steps (:func:`agents.localizer.features.collate`) the logit is

    logit_i = alpha * log prior_i  +  max_h lik_{i,h}  +  room_i  +  gcn_i

- ``prior_i``: the belief after the reported moves, from the localizer's own last belief and the path
  its last answer gave (as the Bayesian filter moves it, :class:`agents.scripted.localizer.FilterLocalizer`);
- ``lik_{i,h}``: how well the description fits viewpoint ``i`` facing heading ``h``: learned weights of
  the objects said and there, said and not there, there and not said (initialised to the filter's
  log-likelihood, ``eps``, ``miss``), plus a dot product between the description's bag of (direction,
  object) embeddings and the viewpoint's tags by direction at that heading;
- ``room_i``: the said room against the viewpoint's (weights initialised to the filter's
  ``room_eps``). Room names are not embedded: a Matterport house names most of its rooms ``room N``,
  and an embedding of those only learns the training houses;
- ``gcn_i``: ``gcn_layers`` rounds of message passing over the house graph (a residual GCN) on each
  viewpoint's features (hops from the last belief, from the path's end and from the start, the prior,
  the fit), read out to one number (its last layer starts at 0). It reads no names (no embeddings), so
  what it learns holds in houses it never saw rather than memorising the training houses.

So an untrained model is the filter (with a floor on the prior), and training on game-play moves it
from there. Torch only; 67,400 parameters at the defaults (nearly all in the two object-embedding
tables) and a 16-wide GCN: CPU-fast.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
import torch.nn.functional as F
from torch import nn

from agents.localizer.features import N_FEATS, WORDS, direction_matrix
from scenarios.errors import ScenarioError, one_line

__all__ = ["LocalizerConfig", "LocalizerModel", "LocalizerCheckpointError", "CONFIG_FILE", "WEIGHTS_FILE"]

CONFIG_FILE = "localizer_config.json"
WEIGHTS_FILE = "model.safetensors"
FORMAT = "cvdn-localizer"
FORMAT_VERSION = 1


class LocalizerCheckpointError(ScenarioError):
    """A localizer checkpoint folder that cannot be loaded (one line, naming the folder)."""


@dataclass
class LocalizerConfig:
    """Sizes and the filter-like settings of a learned localizer."""

    dim: int = 32
    "width of the object and direction embeddings"
    hidden: int = 16
    "width of the GCN over the house graph"
    gcn_layers: int = 2
    "rounds of message passing"
    tag_buckets: int = 1024
    "hashed object-name ids"
    follow: float = 0.5
    "share of the prior put where the last answer's path leads (as the filter's follow)"
    eps: float = 0.02
    "initial weights of objects said (as the filter's eps)"
    room_eps: float = 0.02
    "initial weights of the room said (as the filter's room_eps)"
    miss: float = 0.3
    "initial weight of objects in view and not said (as the filter's miss)"

    def __post_init__(self) -> None:
        for name in ("dim", "hidden", "tag_buckets"):
            if getattr(self, name) < 2:
                raise ValueError(f"{name} must be >= 2, not {getattr(self, name)}")
        if self.gcn_layers < 0:
            raise ValueError(f"gcn_layers must be >= 0, not {self.gcn_layers}")
        if not 0.0 <= self.follow <= 1.0:
            raise ValueError(f"follow must be in [0, 1], not {self.follow}")
        for name in ("eps", "room_eps", "miss"):
            if not 0.0 < getattr(self, name) < 1.0:
                raise ValueError(f"{name} must be in (0, 1), not {getattr(self, name)}")


class GCNLayer(nn.Module):
    """``h + relu(W_self h + W_nbr (A h))``: one residual round of message passing."""

    def __init__(self, hidden: int):
        super().__init__()
        self.self_proj = nn.Linear(hidden, hidden)
        self.nbr_proj = nn.Linear(hidden, hidden, bias=False)

    def forward(self, h: torch.Tensor, edges: torch.Tensor, edge_w: torch.Tensor) -> torch.Tensor:
        # h (N, H) the flattened viewpoints; edges (2, E) source, target; edge_w (E,)
        agg = torch.zeros_like(h).index_add_(0, edges[1], h[edges[0]] * edge_w[:, None])  # (N, H) = A h
        return h + F.relu(self.self_proj(h) + self.nbr_proj(agg))


class LocalizerModel(nn.Module):
    """Logits over a house's viewpoints from a batch of ``locate`` steps (see the module docstring)."""

    def __init__(self, config: LocalizerConfig):
        super().__init__()
        self.config = c = config
        self.tag_emb = nn.Embedding(c.tag_buckets, c.dim, padding_idx=0)
        self.said_emb = nn.Embedding(c.tag_buckets, c.dim, padding_idx=0)
        self.dir_emb = nn.Embedding(len(WORDS) + 1, c.dim, padding_idx=0)
        for emb in (self.tag_emb, self.said_emb, self.dir_emb):
            nn.init.normal_(emb.weight, std=0.3)
        self.register_buffer("directions", torch.from_numpy(direction_matrix()), persistent=False)
        # hits, misses, extras; room is / is not the viewpoint's: the filter's log-likelihood
        self.w_obj = nn.Parameter(torch.tensor([math.log1p(-c.eps), math.log(c.eps), math.log(c.miss)]))
        self.w_room = nn.Parameter(torch.tensor([math.log1p(-c.room_eps), math.log(c.room_eps)]))
        self.alpha = nn.Parameter(torch.tensor(1.0))
        self.dot_scale = nn.Parameter(torch.tensor(0.0))
        self.node_in = nn.Linear(N_FEATS + 3, c.hidden)
        self.gcn = nn.ModuleList(GCNLayer(c.hidden) for _ in range(c.gcn_layers))
        self.head = nn.Linear(c.hidden, 1)
        nn.init.zeros_(self.head.weight)
        nn.init.zeros_(self.head.bias)

    def tag_scores(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        """(B, V, 12) dot products of the description with each viewpoint's tags by direction at each
        heading."""
        names = self.tag_emb(batch["house_tags"])  # (H, T, D)
        u = torch.einsum("hvkt,htd->hvkd", batch["house_cols"], names)  # (H, V, 12, D) per absolute heading
        u = u[batch["house_of"]]  # (B, V, 12, D)
        said = self.said_emb(batch["said_tags"]) * self.dir_emb(batch["said_dirs"])  # (B, K, D)
        words = F.one_hot(batch["said_dirs"], len(WORDS) + 1)[..., 1:].to(u.dtype)  # (B, K, W)
        per_word = torch.einsum("bkw,bkd->bwd", words, said) * self.dir_emb.weight[1:]  # (B, W, D)
        s = torch.einsum("bvkd,bwd->bvkw", u, per_word)  # (B, V, 12, W)
        dots = torch.einsum("whk,bvkw->bvh", self.directions, s) / math.sqrt(u.shape[-1])  # (B, V, 12)
        return dots

    def forward(self, batch: dict[str, torch.Tensor], targets: torch.Tensor | None = None) -> dict[str, Any]:
        """``{"logits": (B, V)}`` (padding viewpoints at -1e9), and ``"loss"`` (cross-entropy) with
        ``targets`` (B,) the true viewpoints' indices."""
        mask = batch["mask"]  # (B, V)
        b, v = mask.shape
        fit = batch["match"] @ self.w_obj  # (B, V, 12) the filter-like fit at each heading
        lik = (fit + self.dot_scale * self.tag_scores(batch)).amax(dim=-1)  # (B, V)
        lik = lik + batch["room"] @ self.w_room  # (B, V)
        prior = batch["prior_logp"]  # (B, V)
        # what the GCN reads is the same in any house (no names): hops, flags, prior and fit
        x = torch.cat(
            [batch["feats"], prior[..., None] / 10, lik[..., None] / 10, fit.amax(-1)[..., None] / 10], -1
        )
        h = F.relu(self.node_in(x)).view(b * v, -1)  # (B V, H)
        for layer in self.gcn:
            h = layer(h, batch["edges"], batch["edge_w"])
        logits = self.alpha * prior + lik + self.head(h).view(b, v)  # (B, V)
        logits = logits.masked_fill(~mask, -1e9)
        out: dict[str, Any] = {"logits": logits}
        if targets is not None:
            out["loss"] = F.cross_entropy(logits, targets)
        return out

    # ------------------------------------------------------------------ checkpoints
    def save_pretrained(self, folder: str | Path, extra: dict | None = None) -> Path:
        """Write ``model.safetensors`` and ``localizer_config.json`` (the config, and ``extra``) to
        ``folder``."""
        from safetensors.torch import save_model

        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        save_model(self, str(out / WEIGHTS_FILE), metadata={"format": FORMAT, "version": str(FORMAT_VERSION)})
        meta = {"format": FORMAT, "format_version": FORMAT_VERSION, "config": dataclasses.asdict(self.config)}
        (out / CONFIG_FILE).write_text(json.dumps({**meta, **(extra or {})}, indent=2) + "\n")
        return out

    @classmethod
    def from_pretrained(cls, folder: str | Path) -> LocalizerModel:
        """Load what :meth:`save_pretrained` wrote; a folder it cannot read is a one-line
        :class:`LocalizerCheckpointError`."""
        from safetensors.torch import load_model

        src = Path(folder)
        config = read_config(src)
        model = cls(config)
        try:
            load_model(model, str(src / WEIGHTS_FILE), strict=True)
        except (RuntimeError, ValueError) as exc:
            raise LocalizerCheckpointError(
                f"{src}: weights do not fit its {CONFIG_FILE} ({str(exc).splitlines()[0][:300]})"
            ) from None
        except Exception as exc:  # safetensors' own error: a truncated or damaged file
            if not (type(exc).__module__.startswith("safetensors") or isinstance(exc, OSError)):
                raise
            raise LocalizerCheckpointError(
                f"{src}: {WEIGHTS_FILE} is damaged ({one_line(exc)[:300]})"
            ) from None
        model.eval()
        return model


def read_config(src: Path) -> LocalizerConfig:
    """The :class:`LocalizerConfig` of checkpoint folder ``src`` (LocalizerCheckpointError if unreadable)."""
    try:
        meta = json.loads((src / CONFIG_FILE).read_text())
    except (OSError, UnicodeError, ValueError) as exc:
        raise LocalizerCheckpointError(f"{src}: cannot read {CONFIG_FILE} ({one_line(exc)[:200]})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT or not isinstance(meta.get("config"), dict):
        raise LocalizerCheckpointError(f"{src}: {CONFIG_FILE} is not a learned localizer's config")
    if meta.get("format_version") != FORMAT_VERSION:
        raise LocalizerCheckpointError(
            f"{src}: format version {meta.get('format_version')!r}, expected {FORMAT_VERSION}"
        )
    fields = {f.name for f in dataclasses.fields(LocalizerConfig)}
    sizes = [meta["config"].get(k) for k in ("dim", "hidden", "gcn_layers", "tag_buckets")]
    if any(
        isinstance(x, int) and x > 1 << 20 for x in sizes
    ):  # before building: it would allocate for minutes
        raise LocalizerCheckpointError(f"{src}: {CONFIG_FILE} gives sizes no localizer has ({sizes})")
    try:
        return LocalizerConfig(**{k: v for k, v in meta["config"].items() if k in fields})
    except (TypeError, ValueError) as exc:
        raise LocalizerCheckpointError(
            f"{src}: {CONFIG_FILE} gives no model ({one_line(exc)[:200]})"
        ) from None
