//! Serving a page's router on a local address: the editor's and the study's
//! servers share it (axum on a current-thread tokio runtime).

use crate::error::{Error, Result};

/// Serves `router` on `addr` (`host:port`, port 0 for a free one) until
/// `until` completes; `on_listen` receives the page's address once bound.
pub(crate) fn serve(
    addr: &str,
    router: axum::Router,
    on_listen: impl FnOnce(&str),
    until: impl std::future::Future<Output = ()> + Send + 'static,
) -> Result<()> {
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| Error::Internal(format!("the server's runtime: {e}")))?;
    runtime.block_on(async move {
        let listener = tokio::net::TcpListener::bind(addr)
            .await
            .map_err(|e| Error::invalid(format!("--addr {addr}: {e}")))?;
        let local = listener
            .local_addr()
            .map_err(|e| Error::Internal(e.to_string()))?;
        on_listen(&format!("http://{local}/"));
        axum::serve(listener, router)
            .with_graceful_shutdown(until)
            .await
            .map_err(|e| Error::Internal(format!("the server: {e}")))
    })
}
