//! LeRobot v3.0's file layout and defaults (`lerobot/datasets/utils.py`).

/// The dataset format version this crate writes and reads.
pub const CODEBASE_VERSION: &str = "v3.0";
/// Files per chunk directory.
pub const CHUNKS_SIZE: usize = 1000;
/// A data file is closed once it holds this many MB.
pub const DATA_FILES_SIZE_IN_MB: usize = 100;
/// LeRobot's default for video files (none are written; info.json has it).
pub const VIDEO_FILES_SIZE_IN_MB: usize = 200;
/// The schema, fps, totals and paths.
pub const INFO_PATH: &str = "meta/info.json";
/// Per-feature statistics.
pub const STATS_PATH: &str = "meta/stats.json";
/// Task strings and their indices.
pub const TASKS_PATH: &str = "meta/tasks.parquet";
/// The episodes tables' directory.
pub const EPISODES_DIR: &str = "meta/episodes";
/// The data files' directory.
pub const DATA_DIR: &str = "data";
/// The data files' path template, as info.json states it.
pub const DATA_PATH: &str = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet";

/// The data file `file` of chunk `chunk`.
pub fn data_path(chunk: usize, file: usize) -> String {
    format!("{DATA_DIR}/chunk-{chunk:03}/file-{file:03}.parquet")
}

/// The episodes table `file` of chunk `chunk`.
pub fn episodes_path(chunk: usize, file: usize) -> String {
    format!("{EPISODES_DIR}/chunk-{chunk:03}/file-{file:03}.parquet")
}

/// The (chunk, file) after `at` (`update_chunk_file_indices`).
pub fn next_file((chunk, file): (usize, usize)) -> (usize, usize) {
    if file + 1 == CHUNKS_SIZE {
        (chunk + 1, 0)
    } else {
        (chunk, file + 1)
    }
}

/// The parquet files of a table directory (`data` or `meta/episodes`):
/// `chunk-*/file-*.parquet`, in order.
pub fn table_files(dir: &std::path::Path) -> std::io::Result<Vec<std::path::PathBuf>> {
    let mut files = Vec::new();
    let mut chunks: Vec<_> = std::fs::read_dir(dir)?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_dir())
        .collect();
    chunks.sort();
    for chunk in chunks {
        let mut in_chunk: Vec<_> = std::fs::read_dir(&chunk)?
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| p.extension().is_some_and(|e| e == "parquet"))
            .collect();
        in_chunk.sort();
        files.extend(in_chunk);
    }
    Ok(files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_follow_the_template() {
        assert_eq!(data_path(0, 0), "data/chunk-000/file-000.parquet");
        assert_eq!(
            episodes_path(1, 12),
            "meta/episodes/chunk-001/file-012.parquet"
        );
        assert_eq!(next_file((0, 998)), (0, 999));
        assert_eq!(next_file((0, 999)), (1, 0));
    }
}
