//! Merging the folders of a sharded study into one.

use super::*;

/// Combines the slices of a sharded study (folders written with `--shard K/N`) into `out`:
/// the same `study.json`, `trials.jsonl`, `summary.json` and curves as one unsharded run.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Summary, StudyError> {
    if dirs.is_empty() {
        return Err(StudyError::NoShards);
    }
    let mut infos = Vec::new();
    for d in dirs {
        let p = d.join("study.json");
        let text = std::fs::read_to_string(&p).map_err(|e| file_err(&p, e))?;
        let info: StudyInfo = serde_json::from_str(&text)
            .map_err(|e| file_err(&p, format!("not a study description: {e}")))?;
        infos.push((d, info));
    }
    let first = infos[0].1.clone();
    let Some(shard0) = first.shard else {
        return Err(file_err(
            &infos[0].0.join("study.json"),
            "not a shard (its study.json names no slice)",
        ));
    };
    let mut seen = vec![None; shard0.count as usize];
    let mut lines = BTreeMap::new();
    for (d, info) in &infos {
        let p = d.join("study.json");
        let Some(sh) = info.shard else {
            return Err(file_err(&p, "not a shard (its study.json names no slice)"));
        };
        let mut a = info.clone();
        a.shard = first.shard;
        if let Some(f) = differs(&a, &first) {
            return Err(file_err(
                &p,
                format!(
                    "a different study from {} ({f} differs)",
                    infos[0].0.display()
                ),
            ));
        }
        if sh.count != shard0.count {
            return Err(file_err(
                &p,
                format!(
                    "shard {}/{} does not go with {}/{}",
                    sh.index, sh.count, shard0.index, shard0.count
                ),
            ));
        }
        if let Some(other) = seen[sh.index as usize].replace(d.to_path_buf()) {
            return Err(file_err(
                &p,
                format!(
                    "shard {}/{} is also in {}",
                    sh.index,
                    sh.count,
                    other.display()
                ),
            ));
        }
        let recs = read_trials(&d.join("trials.jsonl"))?;
        let want = info.trials_in_slice();
        if (recs.len() as u64) < want {
            return Err(file_err(
                &d.join("trials.jsonl"),
                format!(
                    "shard {}/{} has {} of its {want} trials; finish it (resume it) before merging",
                    sh.index,
                    sh.count,
                    recs.len()
                ),
            ));
        }
        for (i, v) in recs {
            if !sh.contains(i) || i >= info.trials {
                return Err(file_err(
                    &d.join("trials.jsonl"),
                    format!("trial {i} is not part of shard {}/{}", sh.index, sh.count),
                ));
            }
            lines.insert(i, v);
        }
    }
    if let Some(k) = seen.iter().position(|s| s.is_none()) {
        return Err(StudyError::MissingShard {
            index: k as u64,
            count: shard0.count,
        });
    }
    let mut info = first;
    info.shard = None;
    std::fs::create_dir_all(out).map_err(|e| file_err(out, e))?;
    if out.join("trials.jsonl").exists() {
        return Err(file_err(
            &out.join("trials.jsonl"),
            "exists: merge into an empty folder",
        ));
    }
    write_atomic(&out.join("study.json"), json_pretty(&info).as_bytes())?;
    write_outputs(out, &info, &lines)
}
