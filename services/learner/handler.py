"""The learner's requests on its store: learn, list, get, delete, refine."""

from __future__ import annotations

import bisect
import logging
import threading
import time
from collections.abc import Callable

import tlgc
from schemas.refinement import CorrectedDemo, CorrectionPair, Refinement
from schemas.skills import (
    DeleteReply,
    DeleteRequest,
    EncodeOptions,
    LearnReply,
    LearnRequest,
    ListSkillsRequest,
    ModelReply,
    ModelRequest,
    ModelUpdate,
    SkillInfo,
    SkillList,
)
from schemas.system import ErrorReply
from services.common import convert as _convert
from services.learner import limits
from services.learner.records import (
    ModelStore,
    RequestOutcome,
    RequestRepeated,
    RevisionConflict,
    RevisionDraft,
    RevisionRecord,
    SkillNotFound,
    StoredRevision,
    StoreError,
)

log = logging.getLogger("tlgc.learner")


REFINE_ATTEMPTS = 3  # compare-and-set retries when another change lands first


def learner_errors(exc: BaseException) -> ErrorReply | None:
    """Map the learner's exceptions to error replies (None: not one of them)."""
    message = str(exc)
    if isinstance(exc, SkillNotFound):
        return ErrorReply(code="not_found", message=message)
    if isinstance(exc, RevisionConflict):
        return ErrorReply(code="conflict", message=message)
    if isinstance(exc, tlgc.InvalidInput):
        return ErrorReply(code="invalid_input", message=message)
    if isinstance(exc, tlgc.TLGCError):
        return ErrorReply(code="infeasible", message=message)
    if isinstance(exc, StoreError):  # names the cause (disk full, I/O error, ...)
        return ErrorReply(code="internal", message=message)
    return None


class Learner:
    """The learner's handlers over a store: message in, message out.

    Parameters
    ----------
    store : ModelStore
    on_update : callable, optional
        Called with every :class:`ModelUpdate`, after the change is durable.
    clock : callable
        Wall-clock time, [ns].
    """

    def __init__(
        self,
        store: ModelStore,
        *,
        on_update: Callable[[ModelUpdate], None] | None = None,
        clock: Callable[[], int] = time.time_ns,
    ) -> None:
        self.store = store
        self.on_update = on_update
        self.clock = clock
        self._lock = threading.Lock()
        self._generation = 0
        self._listing: SkillList | None = None

    # --- handlers ------------------------------------------------------------

    def learn(self, req: LearnRequest) -> LearnReply:
        """Encode the demonstrations and store the model as a new revision.

        A request over the limits (:mod:`services.learner.limits`) is refused
        before any work. A ``request_id`` that already made a revision gets
        that revision's reply, and nothing is learnt again.
        """
        if req.request_id is not None:
            earlier = self.store.find_request(req.request_id)
            if earlier is not None:
                return self._replayed(earlier, req.name)
        limits.check_learn(req)
        log.info("learning %s (request %s)", req.name, req.request_id)
        start = time.perf_counter()
        model = _convert.encode(req)
        blob = tlgc.model_to_bytes(model)
        encode_s = time.perf_counter() - start
        draft = RevisionDraft(
            kind="learned",
            created_ns=self.clock(),
            n_demos=model.n_demos,
            n_points=model.n_points,
            n_corrections=0,
            options=req.options.model_dump_json(),
            model=blob,
        )
        try:
            record = self.store.add_revision(
                req.name, draft, request_id=req.request_id, encode_s=encode_s
            )
        except RequestRepeated as repeated:  # the same id, learnt meanwhile
            return self._replayed(repeated.outcome, req.name)
        info = skill_info(record, has_orientation=model.has_orientation)
        self._changed(
            ModelUpdate(
                name=req.name,
                event="learned",
                revision=record.revision,
                stamp_ns=record.created_ns,
                info=info,
            )
        )
        return LearnReply(info=info, encode_s=encode_s)

    def list_skills(self, req: ListSkillsRequest) -> SkillList:
        """List the latest revision of the skills whose name starts with the prefix."""
        listing = self._full_listing()
        if not req.prefix:
            return listing
        lo = bisect.bisect_left(listing.names, req.prefix)
        hi = lo
        while hi < len(listing.names) and listing.names[hi].startswith(req.prefix):
            hi += 1
        return SkillList.model_construct(
            names=listing.names[lo:hi],
            revisions=listing.revisions[lo:hi],
            updated_ns=listing.updated_ns[lo:hi],
        )

    def get_model(self, req: ModelRequest) -> ModelReply:
        """Return one revision of a skill (the latest by default)."""
        stored = self.store.get(req.name, req.revision)
        geometry = None
        if req.include_geometry:
            geometry = _convert.geometry(tlgc.model_from_bytes(stored.model))
        return ModelReply(
            info=skill_info(
                stored.record, has_orientation=_convert.has_orientation(stored.model)
            ),
            model=stored.model,
            corrections=_convert.corrections_from_bytes(stored.corrections),
            geometry=geometry,
        )

    def delete(self, req: DeleteRequest) -> DeleteReply:
        """Delete every revision of a skill."""
        count = self.store.delete(req.name)
        # Revisions are 1..latest without gaps (only whole skills are deleted).
        self._changed(
            ModelUpdate(
                name=req.name, event="deleted", revision=count, stamp_ns=self.clock()
            )
        )
        return DeleteReply(name=req.name, deleted_revisions=count)

    def refine(self, req: Refinement) -> LearnReply:
        """Apply a correction to a skill, making a new revision (paper §6).

        A corrected demonstration re-encodes the skill with it (``tlgc.add_demo``
        or ``tlgc.replace_demo``); the correction pairs kept so far stay while
        the number of directrix points is unchanged. An original/corrected pair
        is validated by ``tlgc.Correction.from_pair`` and kept beside the
        unchanged model; it carries orientations exactly when the skill does.
        With ``base_revision`` the skill must still be at that revision;
        without, the correction applies to the latest, retrying if another
        change lands meanwhile.

        The correction is checked against the model before anything is stored
        (a pair must correct a reproduction of it, and hold together with the
        pairs kept), so that a bad one never becomes a revision. A repeated
        ``request_id`` gets the first reply, as for :meth:`learn`.
        """
        if req.request_id is not None:
            earlier = self.store.find_request(req.request_id)
            if earlier is not None:
                return self._replayed(earlier, req.name)
        for attempt in range(1, REFINE_ATTEMPTS + 1):
            base = self.store.get(req.name, req.base_revision)
            start = time.perf_counter()
            draft = self._refined_draft(base, req.correction)
            encode_s = time.perf_counter() - start
            try:
                record = self.store.add_revision(
                    req.name,
                    draft,
                    parent=base.record.revision,
                    request_id=req.request_id,
                    encode_s=encode_s,
                )
            except RequestRepeated as repeated:
                return self._replayed(repeated.outcome, req.name)
            except RevisionConflict:
                if req.base_revision is not None or attempt == REFINE_ATTEMPTS:
                    raise
                continue
            info = skill_info(
                record, has_orientation=_convert.has_orientation(draft.model)
            )
            self._changed(
                ModelUpdate(
                    name=req.name,
                    event="refined",
                    revision=record.revision,
                    stamp_ns=record.created_ns,
                    info=info,
                )
            )
            return LearnReply(info=info, encode_s=encode_s)
        raise RevisionConflict(
            f"skill {req.name!r} kept changing; refinement not applied"
        )

    # --- helpers -------------------------------------------------------------

    def _refined_draft(
        self, base: StoredRevision, correction: CorrectedDemo | CorrectionPair
    ) -> RevisionDraft:
        pairs = _convert.corrections_from_bytes(base.corrections)
        limits.check_correction(
            correction,
            n_demos=base.record.n_demos,
            n_points=base.record.n_points,
            options=EncodeOptions.model_validate_json(base.record.options),
            n_corrections=len(pairs),
            has_orientation=_convert.has_orientation(base.model),
        )
        if isinstance(correction, CorrectionPair):
            pairs.append(correction)
            # Every pair kept must hold at once on a reproduction of the model
            # (its directrix stands for one): tlgc refuses a pair of another
            # length, and contradicting pairs as infeasible.
            directrix = tlgc.model_from_bytes(base.model).directrix
            tlgc.apply_corrections(directrix, [_convert.correction(p) for p in pairs])
            model_bytes = base.model
            n_demos, n_points = base.record.n_demos, base.record.n_points
        else:
            model = tlgc.model_from_bytes(base.model)
            demo = correction.demo.to_numpy()
            orientation = correction.orientation
            turns = orientation.to_numpy() if orientation is not None else None
            if correction.replace_index is None:
                refined = tlgc.add_demo(model, demo, orientation=turns)
            else:
                refined = tlgc.replace_demo(
                    model, correction.replace_index, demo, orientation=turns
                )
            model_bytes = tlgc.model_to_bytes(refined)
            n_demos, n_points = refined.n_demos, refined.n_points
            if pairs and n_points != base.record.n_points:
                log.warning(
                    "%s: dropped %d correction pair(s): the directrix now has %d "
                    "points, not %d",
                    base.record.name,
                    len(pairs),
                    n_points,
                    base.record.n_points,
                )
                pairs = []
        return RevisionDraft(
            kind="refined",
            created_ns=self.clock(),
            n_demos=n_demos,
            n_points=n_points,
            n_corrections=len(pairs),
            options=base.record.options,
            model=model_bytes,
            corrections=_convert.corrections_to_bytes(pairs),
        )

    def _replayed(self, outcome: RequestOutcome, name: str) -> LearnReply:
        """Return the reply of the request that first used this id."""
        if outcome.record.name != name:
            raise RevisionConflict(
                f"request_id {outcome.request_id} already made a revision of "
                f"{outcome.record.name!r}, not {name!r}; use a new id for each request"
            )
        log.info(
            "repeated request %s: revision %d of %s, made before",
            outcome.request_id,
            outcome.record.revision,
            name,
        )
        info = skill_info(
            outcome.record, has_orientation=self._has_orientation(outcome)
        )
        return LearnReply(info=info, encode_s=outcome.encode_s)

    def _has_orientation(self, outcome: RequestOutcome) -> bool:
        """Tell whether the revision a request made holds orientations.

        False when the revision is gone (deleted, or deleted and learnt anew
        with other bytes): the outcome keeps the record, not the model.
        """
        record = outcome.record
        try:
            stored = self.store.get(record.name, record.revision)
        except SkillNotFound:
            return False
        if stored.record.model_sha256 != record.model_sha256:
            return False
        return _convert.has_orientation(stored.model)

    def _full_listing(self) -> SkillList:
        with self._lock:
            cached, generation = self._listing, self._generation
        if cached is not None:
            return cached
        rows = self.store.listing()
        # The rows come from the store, which only holds validated names.
        listing = SkillList.model_construct(
            names=[r.name for r in rows],
            revisions=[r.revision for r in rows],
            updated_ns=[r.updated_ns for r in rows],
        )
        with self._lock:
            if self._generation == generation:
                self._listing = listing
        return listing

    def _changed(self, update: ModelUpdate) -> None:
        with self._lock:
            self._generation += 1
            self._listing = None
        if self.on_update is not None:
            try:
                self.on_update(update)
            except Exception:  # the change is durable already; a lost event is logged
                log.exception("could not publish the update of %s", update.name)


def skill_info(record: RevisionRecord, *, has_orientation: bool = False) -> SkillInfo:
    """Return the message form of a store record.

    ``has_orientation`` comes from the model (the store does not keep it).
    """
    return SkillInfo(
        name=record.name,
        revision=record.revision,
        kind=record.kind,  # type: ignore[arg-type]
        created_ns=record.created_ns,
        n_demos=record.n_demos,
        n_points=record.n_points,
        n_corrections=record.n_corrections,
        has_orientation=has_orientation,
        options=EncodeOptions.model_validate_json(record.options),
        model_sha256=record.model_sha256,
        model_size=record.model_size,
    )
