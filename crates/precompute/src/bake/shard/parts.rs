//! The part files of a sharded bake as its steps and its merge read them: a part checked on
//! load, the complete set of a step's parts, and each step's payload (formats/docs/part.md).

use std::path::{Path, PathBuf};

use cloth_formats::part::{self, PartError, PartHeader, PayloadReader, PayloadWriter};
use cloth_formats::quote::quote_path;
use yarn_geometry::KeyedPlan;

use super::tasks::holds;
use super::{Job, ShardError, Step};
use crate::bake::context::KeptPiece;
use crate::bake::passes::{ContextDone, Prepared};
use crate::bake::stages::Scattering;
use crate::halves::Halves;
use crate::scatter::ScatterTable;
use crate::transport::{Basis, read_gram};

/// A part file read and checked: its header and payload.
#[derive(Clone)]
pub struct Part {
    pub path: PathBuf,
    pub header: PartHeader,
    bytes: Vec<u8>,
}

impl Part {
    /// Reads the part at `path`; its checksum and header are checked, its payload is read
    /// when a step needs it.
    pub fn load(path: &Path) -> Result<Part, ShardError> {
        let err = |source| ShardError::Part {
            path: path.to_path_buf(),
            source,
        };
        let bytes = part::read(path).map_err(err)?;
        let (header, _) = part::decode(&bytes).map_err(err)?;
        Ok(Part {
            path: path.to_path_buf(),
            header,
            bytes,
        })
    }

    /// The part from bytes already in memory (`path` names it in messages).
    pub fn from_bytes(path: &Path, bytes: Vec<u8>) -> Result<Part, ShardError> {
        let (header, _) = part::decode(&bytes).map_err(|source| ShardError::Part {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Part {
            path: path.to_path_buf(),
            header,
            bytes,
        })
    }

    pub(super) fn payload(&self) -> PayloadReader<'_> {
        let (_, payload) = part::decode(&self.bytes).expect("checked on load");
        PayloadReader::new(payload)
    }

    pub(super) fn bad(&self, source: PartError) -> ShardError {
        ShardError::Part {
            path: self.path.clone(),
            source,
        }
    }

    pub(super) fn mismatch(&self, what: String) -> ShardError {
        ShardError::Mismatch {
            path: self.path.clone(),
            what,
        }
    }
}

/// The one optics part among `parts`.
pub(super) fn one_optics(parts: &[Part]) -> Result<&Part, ShardError> {
    let mut optics = parts.iter().filter(|p| p.header.step == "optics");
    let first = optics.next().ok_or_else(|| ShardError::Missing {
        what: "the optics part (clothbake WEAVE.toml --step optics)".into(),
    })?;
    if let Some(again) = optics.next() {
        return Err(ShardError::Duplicate {
            path: again.path.clone(),
            other: first.path.clone(),
            step: "optics",
            index: 0,
            of: 1,
        });
    }
    Ok(first)
}

/// Every shard of `step` once, each holding the contexts [`assign`] gives it, in index
/// order.
pub(super) fn complete_set<'a>(
    parts: &'a [Part],
    step: Step,
    plan: &KeyedPlan,
) -> Result<Vec<&'a Part>, ShardError> {
    let of_step: Vec<&Part> = parts
        .iter()
        .filter(|p| p.header.step == step.name())
        .collect();
    let Some(&first) = of_step.first() else {
        return Err(ShardError::Missing {
            what: format!("every {} part (none given)", step.name()),
        });
    };
    let of = first.header.of;
    let mut slots: Vec<Option<&Part>> = vec![None; of as usize];
    let split = holds(plan, step, of);
    for p in of_step {
        let h = &p.header;
        if h.of != of {
            return Err(p.mismatch(format!(
                "is shard {} of {}, but {} is of {of}",
                h.shard,
                h.of,
                quote_path(&first.path)
            )));
        }
        let Some(slot) = slots.get_mut(h.shard as usize) else {
            return Err(p.mismatch(format!("is shard {} of only {of}", h.shard)));
        };
        if let Some(other) = slot {
            return Err(ShardError::Duplicate {
                path: p.path.clone(),
                other: other.path.clone(),
                step: step.name(),
                index: h.shard,
                of,
            });
        }
        let want: Vec<u32> = split[h.shard as usize].iter().map(|&c| c as u32).collect();
        if h.contexts != want {
            return Err(p.mismatch(format!(
                "holds contexts {:?}, shard {} of {of} holds {want:?}",
                h.contexts, h.shard
            )));
        }
        *slot = Some(p);
    }
    let missing: Vec<String> = (0..of)
        .filter(|&i| slots[i as usize].is_none())
        .map(|i| i.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(ShardError::Missing {
            what: format!("{} shard(s) {} of {of}", step.name(), missing.join(", ")),
        });
    }
    Ok(slots.into_iter().flatten().collect())
}

/// Every context's Gram matrix from the light parts, in context order.
pub(super) fn grams(
    parts: &[Part],
    plan: &KeyedPlan,
    n_dir: usize,
) -> Result<Vec<faer::Mat<f64>>, ShardError> {
    let mut by_context: Vec<Option<faer::Mat<f64>>> = vec![None; plan.contexts.len()];
    for p in complete_set(parts, Step::Light, plan)? {
        let mut r = p.payload();
        for &c in &p.header.contexts {
            by_context[c as usize] = Some(read_gram(&mut r, n_dir).map_err(|e| p.bad(e))?);
        }
        r.finish().map_err(|e| p.bad(e))?;
    }
    Ok(by_context
        .into_iter()
        .map(|g| g.expect("a complete set holds every context"))
        .collect())
}

/// The payload of an optics part: the solved albedos, F's lost energy, F of every yarn type.
pub(super) fn write_optics(prepared: &Prepared) -> Vec<u8> {
    let mut w = PayloadWriter::default();
    let types = &prepared.weave.yarn_types;
    w.u32(types.len() as u32);
    types.iter().for_each(|t| w.f32s(&t.albedo));
    w.f64(prepared.f.energy_lost);
    w.u32(prepared.f.tables.len() as u32);
    prepared.f.tables.iter().for_each(|t| t.write(&mut w));
    w.into_bytes()
}

/// The solved weave and F of an optics part (F's tables only `with_f`).
pub(super) fn read_optics(p: &Part, job: &Job, with_f: bool) -> Result<Prepared, ShardError> {
    let mut r = p.payload();
    let types = job.weave.yarn_types.len();
    let n = r.u32("the yarn type count").map_err(|e| p.bad(e))? as usize;
    if n != types {
        return Err(p.mismatch(format!("holds {n} yarn types, the weave has {types}")));
    }
    let mut albedos = Vec::with_capacity(types);
    for _ in 0..types {
        let a = r.f32s("an albedo").map_err(|e| p.bad(e))?;
        let &[r0, g0, b0] = &a[..] else {
            return Err(p.bad(r.error("an albedo is not three values")));
        };
        albedos.push([r0, g0, b0]);
    }
    let energy_lost = r.f64("F's lost energy").map_err(|e| p.bad(e))?;
    let mut tables = Vec::new();
    if with_f {
        let n = r.u32("the F count").map_err(|e| p.bad(e))? as usize;
        if n != types {
            return Err(p.mismatch(format!("holds {n} F tables for {types} yarn types")));
        }
        let b = crate::settings::BakeConfig::of_weave(job.weave);
        let grid = crate::bake::grid_of(job.weave);
        for _ in 0..n {
            let f = ScatterTable::read(&mut r).map_err(|e| p.bad(e))?;
            if f.grid != grid || f.n_u != b.u_cells as usize {
                return Err(p.mismatch(format!(
                    "holds F on a {} x {} grid of {} cells around, not the weave's",
                    f.grid.n_theta, f.grid.n_phi, f.n_u
                )));
            }
            tables.push(f);
        }
        r.finish().map_err(|e| p.bad(e))?;
    }
    let f = Scattering {
        tables,
        energy_lost,
    };
    Ok(Prepared::from_parts(job.weave, &albedos, f, job.opts))
}

pub(super) fn write_done(d: &ContextDone, w: &mut PayloadWriter) {
    w.f64(d.l2_truncation);
    w.f64(d.arriving_truncation);
    w.u64(d.crossings as u64);
    w.u64(d.pieces.len() as u64);
    for p in &d.pieces {
        w.u32(p.key);
        p.l2.iter()
            .chain(&p.l3)
            .for_each(|v| v.write_slot(0, v.len(), w));
        w.f32s(&p.brdf);
    }
}

/// Reads one context's results of a transport part; `piece` and `brdf` are the lengths the
/// weave's grids give a stored piece and a key's BRDF on `basis`.
pub(super) fn read_done(
    r: &mut PayloadReader,
    index: usize,
    basis: &Basis,
    plan: &KeyedPlan,
    (piece, brdf_len): (usize, usize),
) -> Result<ContextDone, PartError> {
    let l2_truncation = r.f64("a truncation error")?;
    let arriving_truncation = r.f64("a truncation error")?;
    let crossings = r.u64("a crossing count")? as usize;
    let kept = &plan.contexts[index].keeps;
    let n = r.u64("a piece count")?;
    if n != kept.len() as u64 {
        return Err(r.error(format!(
            "context {index} holds {n} keys, the plan keeps {}",
            kept.len()
        )));
    }
    let mut pieces = Vec::with_capacity(kept.len());
    for k in kept {
        let key = r.u32("a key")?;
        if key != k.key {
            return Err(r.error(format!("key {key} where the plan keeps {}", k.key)));
        }
        let mut four: [Halves; 4] = Default::default();
        for h in &mut four {
            h.read_slot(r, piece, "a stored piece")?;
        }
        let brdf = r.f32s("a BRDF")?;
        if brdf.len() != brdf_len {
            return Err(r.error(format!(
                "key {key}'s BRDF is not of the weave's grids ({brdf_len} values)"
            )));
        }
        let [l2w, l2f, l3w, l3f] = four;
        pieces.push(KeptPiece {
            key,
            l2: [l2w, l2f],
            l3: [l3w, l3f],
            brdf,
        });
    }
    Ok(ContextDone {
        index,
        basis: basis.clone(),
        pieces,
        l2_truncation,
        arriving_truncation,
        crossings,
    })
}
