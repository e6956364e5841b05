"""The record of every exchange with a provider, kept with the episode (and read by ``replay``).

Layout under ``<episode>/vlm/``:

- ``exchanges.jsonl``: one line per request attempt: ``seq``, ``step`` (decision step), ``kind``
  (``decision`` / ``corrective``), ``attempt``, ``request`` (its file), ``n_turns``, ``n_images``,
  ``last_user_text`` and ``last_user_images`` (sha256 of each image of the last user turn), then
  either ``reply`` (text) or ``error`` (``kind``, ``message``, ``retry_after``), ``latency_s``,
  ``tokens_in``, ``tokens_out``, ``model``, ``finish``, and ``delay_s`` (backoff that followed);
- ``NNNN_request.json``: the whole chat as sent (text, and image file names with their sha256);
- ``images/NNNN_<name>.png``: each image once, when first sent.

Nothing written here ever contains the API key: every string goes through
:func:`vlmexplore.util.redact.redact`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from vlmexplore.core.errors import UserError
from vlmexplore.util.atomic import atomic_write
from vlmexplore.util.redact import redact
from vlmexplore.util.text import clip
from vlmexplore.util.untrusted import UntrustedFolder, finite
from vlmexplore.vlm.chat import ImagePart, ProviderError, RateLimited, Reply, TextPart, Turn


class ExchangeLog:
    def __init__(self, folder: Path | None, secrets: list[str], provider: str, model: str) -> None:
        self.folder = folder
        self.secrets = secrets
        self.provider = provider
        self.model = model
        self.seq = 0
        self._images: dict[str, str] = {}
        self._fh = None
        if folder is not None:
            (folder / "images").mkdir(parents=True, exist_ok=True)
            self._fh = (folder / "exchanges.jsonl").open("a", encoding="utf-8")

    def _s(self, text: str) -> str:
        return redact(text, self.secrets)

    def _image_file(self, p: ImagePart) -> str:
        sha = p.sha256
        if sha not in self._images:
            name = f"images/{len(self._images):04d}_{p.name or 'image'}.png"
            self._images[sha] = name
            if self.folder is not None:
                (self.folder / name).write_bytes(p.png)
        return self._images[sha]

    def _turns_json(self, turns: list[Turn]) -> list[dict[str, Any]]:
        out = []
        for t in turns:
            parts: list[dict[str, Any]] = []
            for p in t.parts:
                if isinstance(p, TextPart):
                    parts.append({"text": self._s(p.text)})
                else:
                    parts.append({"image": self._image_file(p), "sha256": p.sha256})
            out.append({"role": t.role, "parts": parts})
        return out

    def write(self, *, step: int, kind: str, attempt: int, sent: list[Turn], timeout_s: float,
              reply: Reply | None, error: ProviderError | None, delay_s: float = 0.0) -> dict[str, Any]:
        """Record one attempt; returns the jsonl entry (also when not writing to disk)."""
        self.seq += 1
        last_user = next((t for t in reversed(sent) if t.role == "user"), Turn("user"))
        entry: dict[str, Any] = {
            "seq": self.seq, "step": step, "kind": kind, "attempt": attempt,
            "provider": self.provider, "model": reply.model if reply and reply.model else self.model,
            "request": f"{self.seq:04d}_request.json", "n_turns": len(sent),
            "n_images": sum(t.n_images for t in sent),
            "last_user_text": self._s(last_user.text),
            "last_user_images": [p.sha256 for p in last_user.parts if isinstance(p, ImagePart)],
            "reply": self._s(reply.text) if reply is not None else None,
            "error": None,
            "latency_s": round(reply.latency_s if reply else (error.latency_s if error else 0.0), 6),
            "tokens_in": reply.tokens_in if reply else 0,
            "tokens_out": reply.tokens_out if reply else 0,
            "finish": reply.finish if reply else "",
            "delay_s": round(delay_s, 6),
        }
        if error is not None:
            entry["error"] = {"kind": error.kind, "message": self._s(str(error)),
                              "retry_after": error.retry_after if isinstance(error, RateLimited) else None}
        if self.folder is not None and self._fh is not None:
            req = {"seq": self.seq, "step": step, "kind": kind, "attempt": attempt, "provider": self.provider,
                   "model": entry["model"], "timeout_s": timeout_s, "turns": self._turns_json(sent)}
            atomic_write(self.folder / entry["request"], json.dumps(req, indent=1))
            self._fh.write(json.dumps(entry) + "\n")
            self._fh.flush()
        return entry

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


MAX_RECORD_BYTES = 256 * 1024 * 1024
MAX_REPLY_CHARS = 1_000_000


class RecordError(UserError):
    """A VLM record that cannot be replayed (one line naming the file, line and field)."""


def find_exchanges(path: str | Path) -> Path:
    """``exchanges.jsonl`` from an episode folder, its ``vlm/`` folder, or the file itself."""
    p = Path(path).expanduser()
    for cand in (p, p / "exchanges.jsonl", p / "vlm" / "exchanges.jsonl"):
        if cand.is_file() or (cand.exists() and cand.name == "exchanges.jsonl"):
            return cand
    raise FileNotFoundError(str(p))


def _check_exchange(e: Any, where: str) -> dict[str, Any]:
    """One recorded exchange, every field a replay reads of the type it must have."""
    if not isinstance(e, dict):
        raise RecordError(f"{where}: an exchange must be an object")

    def bad(fld: str, what: str) -> RecordError:
        return RecordError(f"{where}, field {fld}: {what}")

    for fld in ("seq", "step", "tokens_in", "tokens_out"):
        v = e.get(fld, 0)
        if v is not None and (not isinstance(v, int) or isinstance(v, bool) or not 0 <= v <= 10**9):
            raise bad(fld, "must be an integer in [0, 1e9]")
    for fld in ("last_user_text", "model", "finish"):
        v = e.get(fld, "")
        if v is not None and (not isinstance(v, str) or len(v) > MAX_REPLY_CHARS):
            raise bad(fld, "must be a string")
    reply = e.get("reply")
    if reply is not None and (not isinstance(reply, str) or len(reply) > MAX_REPLY_CHARS):
        raise bad("reply", f"must be a string of at most {MAX_REPLY_CHARS} characters")
    imgs = e.get("last_user_images", [])
    if not isinstance(imgs, list) or len(imgs) > 1000 or not all(isinstance(x, str) for x in imgs):
        raise bad("last_user_images", "must be a list of strings")
    lat = e.get("latency_s", 0.0)
    if lat is not None and not (finite(lat) and 0 <= float(lat) <= 1e6):
        raise bad("latency_s", "must be a finite number of seconds")
    err = e.get("error")
    if err is not None:
        if not isinstance(err, dict) or not isinstance(err.get("kind", ""), str) \
                or not isinstance(err.get("message", ""), str):
            raise bad("error", "must be an object with a kind and a message")
        ra = err.get("retry_after")
        if ra is not None and not (finite(ra) and 0 <= float(ra) <= 1e6):
            raise bad("error.retry_after", "must be a finite number of seconds")
    return e


def read_exchanges(path: str | Path) -> list[dict[str, Any]]:
    """The exchanges of a record, read as untrusted data (:mod:`vlmexplore.util.untrusted`): a
    regular file of bounded size inside the folder named, each line checked."""
    f = find_exchanges(path)
    folder = UntrustedFolder(f.parent, f"VLM record {clip(str(f.parent), 80)}", RecordError)
    return [_check_exchange(e, f"{f.name} line {no}") for no, e in folder.read_jsonl(f.name, MAX_RECORD_BYTES)]
