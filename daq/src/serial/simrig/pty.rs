//! A pseudo-terminal for one link: the master the controller speaks on, and a thread that reads
//! the station's frames into a bounded queue.

use super::*;

/// A pseudo-terminal: the master the controller speaks on, the slave kept open (so that a
/// station closing its side is not a hang-up), and a thread reading what the station sends.
pub(super) struct Pty {
    pub(super) master: TTYPort,
    pub(super) _slave: TTYPort,
    pub(super) frames: mpsc::Receiver<Frame>,
    /// Cleared when the pty is dropped: its reader thread ends.
    pub(super) wanted: Arc<AtomicBool>,
}

impl Drop for Pty {
    fn drop(&mut self) {
        self.wanted.store(false, Ordering::SeqCst);
    }
}

pub(super) fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> DaqError + '_ {
    move |source| DaqError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Hand a frame from the station to the controller; a full queue drops it and counts it in
/// `dropped`. False once the controller is gone.
pub(super) fn forward(tx: &mpsc::SyncSender<Frame>, frame: Frame, dropped: &AtomicU64) -> bool {
    match tx.try_send(frame) {
        Ok(()) => true,
        Err(mpsc::TrySendError::Full(_)) => {
            dropped.fetch_add(1, Ordering::Relaxed);
            true
        }
        Err(mpsc::TrySendError::Disconnected(_)) => false,
    }
}

impl Pty {
    /// A new pty, reachable at `link` (a symlink replaced atomically); frames the controller has
    /// no room for are counted in `dropped`.
    pub(super) fn open(link: &Path, dropped: Arc<AtomicU64>) -> Result<Pty> {
        let serial = |e: serialport::Error| DaqError::Link {
            message: format!("cannot create a pseudo-terminal: {e}"),
        };
        let (mut master, slave) = TTYPort::pair().map_err(serial)?;
        master.set_timeout(Duration::from_secs(1)).map_err(serial)?;
        let name = slave.name().ok_or_else(|| DaqError::Link {
            message: "the pseudo-terminal has no name".to_string(),
        })?;
        let tmp = PathBuf::from(format!("{}.new", link.display()));
        // Only a link (one a killed simrig left, say) is ever replaced: a file or a device at
        // `link` or at its `.new` is somebody's, and stays.
        for path in [link, tmp.as_path()] {
            if std::fs::symlink_metadata(path).is_ok_and(|m| !m.file_type().is_symlink()) {
                return Err(DaqError::Refused {
                    path: path.display().to_string(),
                    message: "exists and is not a symbolic link; the simulated rig replaces \
                              only a link, so give --link a new path"
                        .to_string(),
                });
            }
        }
        let _ = std::fs::remove_file(&tmp);
        std::os::unix::fs::symlink(&name, &tmp).map_err(io_error(&tmp))?;
        std::fs::rename(&tmp, link).map_err(io_error(link))?;
        let mut reader = master.try_clone_native().map_err(serial)?;
        let (tx, frames) = mpsc::sync_channel(RECEIVE_QUEUE);
        let wanted = Arc::new(AtomicBool::new(true));
        let still = wanted.clone();
        std::thread::Builder::new()
            .name("simrig-reader".to_string())
            .spawn(move || {
                let mut decoder = Decoder::default();
                let mut decoded = Vec::new();
                let mut buf = [0u8; 1024];
                while still.load(Ordering::SeqCst) {
                    match reader.read(&mut buf) {
                        Ok(0) => return,
                        Ok(n) => decoder.push(&buf[..n], &mut decoded),
                        Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                        // No station on the other side yet (or any more): keep listening.
                        Err(_) => std::thread::sleep(Duration::from_millis(20)),
                    }
                    for d in decoded.drain(..) {
                        if let Decoded::Frame(f) = d {
                            if !forward(&tx, f, &dropped) {
                                return;
                            }
                        }
                    }
                }
            })
            .map_err(|source| DaqError::Runtime {
                what: "the simulated rig's reader thread",
                source,
            })?;
        Ok(Pty {
            master,
            _slave: slave,
            frames,
            wanted,
        })
    }
}
