//! `--link PATH`: a stable name for the pseudo-terminal, like a udev `/dev/serial/by-id/…`
//! link. A restarted arm-vdev with the same `--link` replaces it, so armd, configured with
//! the link, finds the "replugged" device at the same path.

use std::io;
use std::path::{Path, PathBuf};

pub struct Link {
    path: PathBuf,
    target: PathBuf,
}

impl Link {
    /// Points `path` at `target`, replacing whatever is there in one step (rename), so a
    /// host retrying the path never sees a half-made link.
    pub fn create(path: &Path, target: &str) -> io::Result<Link> {
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(format!(".tmp{}", std::process::id()));
        let tmp = PathBuf::from(tmp);
        let _ = std::fs::remove_file(&tmp);
        std::os::unix::fs::symlink(target, &tmp)?;
        std::fs::rename(&tmp, path)?;
        Ok(Link {
            path: path.to_path_buf(),
            target: PathBuf::from(target),
        })
    }
}

impl Drop for Link {
    /// Unplugged: the link goes, unless another arm-vdev has taken it over meanwhile.
    fn drop(&mut self) {
        if std::fs::read_link(&self.path).is_ok_and(|t| t == self.target) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}
