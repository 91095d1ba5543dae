//! How outputs are published: every file is written under a `.partial` name and renamed
//! when complete, so a run or sweep that fails or is killed never leaves a file that
//! looks finished.

use std::path::{Path, PathBuf};

use crate::RecordError;

/// The name a file is written under until it is complete: `<name>.partial`.
pub fn partial(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    path.with_file_name(name)
}

/// Renames a completed `<name>.partial` to `<name>`.
pub fn publish(path: &Path) -> Result<PathBuf, RecordError> {
    std::fs::rename(partial(path), path).map_err(|e| RecordError::new(path, e))?;
    Ok(path.to_path_buf())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_is_published_only_by_its_rename() {
        let dir = std::env::temp_dir().join(format!("sans-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("samples.csv");
        assert_eq!(partial(&path), dir.join("samples.csv.partial"));
        assert!(publish(&path).is_err(), "nothing written yet");
        std::fs::write(partial(&path), "t\n").unwrap();
        assert!(!path.exists());
        assert_eq!(publish(&path).unwrap(), path);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "t\n");
        assert!(!partial(&path).exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
