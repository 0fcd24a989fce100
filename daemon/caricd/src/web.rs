//! (being written) The browser tablet client's page and assets.

/// The tablet page's routes.
pub fn router() -> axum::Router {
    axum::Router::new()
}
