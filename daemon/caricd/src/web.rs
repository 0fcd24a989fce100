//! (being written) The browser tablet client's page and assets.

use std::sync::Arc;

/// The tablet page's routes; `default_photo` (encoded bytes) is the photo
/// the page opens when its user picks none.
pub fn router(default_photo: Option<Arc<[u8]>>) -> axum::Router {
    let _ = default_photo;
    axum::Router::new()
}
