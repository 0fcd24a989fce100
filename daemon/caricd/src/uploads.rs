//! Photos kept by Upload for Opens to name by id, until they go unused for
//! the idle timeout; bounded in number and in bytes.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::error::{CallError, Refusal};
use crate::key::Key;

pub struct Uploads {
    photos: HashMap<Key, Stored>,
    max_count: usize,
    max_bytes: u64,
    /// A photo unused this long is forgotten.
    idle: Duration,
}

struct Stored {
    bytes: Arc<Vec<u8>>,
    last_used: Instant,
}

impl Uploads {
    pub fn new(max_count: usize, max_bytes: u64, idle: Duration) -> Self {
        Self {
            photos: HashMap::new(),
            max_count,
            max_bytes,
            idle,
        }
    }

    /// Keeps `photo` (checked already) under a new id.
    pub fn keep(&mut self, photo: Arc<Vec<u8>>) -> Result<Key, CallError> {
        let held = self.photos.values().map(|p| p.bytes.len() as u64).sum::<u64>();
        if self.photos.len() >= self.max_count {
            return Err(CallError::Limit(format!(
                "{} uploaded photos are kept, the most this daemon keeps",
                self.max_count
            )));
        }
        if held + photo.len() as u64 > self.max_bytes {
            let why = format!(
                "uploaded photos are kept up to {} MiB in all, {} MiB held: try later",
                self.max_bytes >> 20,
                held >> 20
            );
            return Err(CallError::Limit(why));
        }
        let id = Key::random().map_err(|e| CallError::Internal(format!("no random photo id: {e}")))?;
        self.photos.insert(
            id,
            Stored {
                bytes: photo,
                last_used: Instant::now(),
            },
        );
        Ok(id)
    }

    /// The photo kept as `id`, its idle time started again.
    pub fn get(&mut self, id: &str) -> Result<Arc<Vec<u8>>, Refusal> {
        match Key::parse(id).and_then(|id| self.photos.get_mut(&id)) {
            Some(stored) => {
                stored.last_used = Instant::now();
                Ok(stored.bytes.clone())
            }
            None => Err(Refusal::BadEvent(format!(
                "no uploaded photo {id:?} (kept {} s after its last use)",
                self.idle.as_secs()
            ))),
        }
    }

    /// Forgets the photos unused for longer than the idle timeout.
    pub fn forget_unused(&mut self) {
        let idle = self.idle;
        self.photos.retain(|_, p| p.last_used.elapsed() <= idle);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn photos_are_kept_within_their_count_and_bytes_and_found_by_id() {
        let mut uploads = Uploads::new(2, 100, Duration::from_secs(60));
        let a = uploads.keep(Arc::new(vec![1; 60])).unwrap();
        assert!(matches!(uploads.keep(Arc::new(vec![2; 50])), Err(CallError::Limit(m)) if m.contains("up to 0 MiB")));
        let b = uploads.keep(Arc::new(vec![3; 40])).unwrap();
        assert!(
            matches!(uploads.keep(Arc::new(vec![4; 1])), Err(CallError::Limit(m)) if m.contains("2 uploaded photos"))
        );
        assert_eq!(uploads.get(&a.to_string()).unwrap()[0], 1);
        assert_eq!(uploads.get(&b.to_string()).unwrap()[0], 3);
        assert!(matches!(uploads.get(&"0".repeat(32)), Err(Refusal::BadEvent(m)) if m.contains("no uploaded photo")));
        assert!(matches!(uploads.get("not hex"), Err(Refusal::BadEvent(_))));
    }

    #[test]
    fn photos_unused_for_the_idle_timeout_are_forgotten() {
        let mut uploads = Uploads::new(2, 100, Duration::ZERO);
        let a = uploads.keep(Arc::new(vec![1; 10])).unwrap();
        std::thread::sleep(Duration::from_millis(2));
        uploads.forget_unused();
        assert!(uploads.get(&a.to_string()).is_err());
        uploads.keep(Arc::new(vec![1; 100])).unwrap();
    }
}
