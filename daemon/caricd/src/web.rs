//! The browser tablet client's page: the bundle built in `clients/web`
//! (committed as `clients/web/dist`, so building caricd needs no npm) and
//! the photo the page opens when its user picks none (behind the bearer
//! token, as every call but health: the photo is a person's).

use std::sync::Arc;

use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;

use crate::auth::Bearer;

/// One file of the bundle: its bytes and content type.
struct Asset {
    bytes: &'static [u8],
    content_type: &'static str,
}

const INDEX: Asset = Asset {
    bytes: include_bytes!("../../../clients/web/dist/index.html"),
    content_type: "text/html; charset=utf-8",
};
const SCRIPT: Asset = Asset {
    bytes: include_bytes!("../../../clients/web/dist/app.js"),
    content_type: "text/javascript; charset=utf-8",
};
const STYLE: Asset = Asset {
    bytes: include_bytes!("../../../clients/web/dist/app.css"),
    content_type: "text/css; charset=utf-8",
};

/// The tablet page's routes; `default_photo` (encoded bytes) is the photo
/// the page opens when its user picks none, served to requests `bearer`
/// admits.
pub fn router(default_photo: Option<Arc<[u8]>>, bearer: Bearer) -> axum::Router {
    axum::Router::new()
        .route("/", get(|| async { asset(&INDEX) }))
        .route("/app.js", get(|| async { asset(&SCRIPT) }))
        .route("/app.css", get(|| async { asset(&STYLE) }))
        .route(
            "/photo",
            get(move |headers: HeaderMap| async move {
                let given = headers.get(header::AUTHORIZATION).and_then(|v| v.to_str().ok());
                if bearer.admits(given) {
                    photo(default_photo.as_deref())
                } else {
                    (StatusCode::UNAUTHORIZED, "the photo wants authorization: Bearer TOKEN").into_response()
                }
            }),
        )
}

fn asset(asset: &Asset) -> Response {
    // no-cache: a browser revalidates, so a rebuilt daemon serves its own page.
    (
        [
            (header::CONTENT_TYPE, asset.content_type),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        asset.bytes,
    )
        .into_response()
}

fn photo(bytes: Option<&[u8]>) -> Response {
    match bytes {
        None => (StatusCode::NOT_FOUND, "caricd serves no default photo (--photo)").into_response(),
        Some(bytes) => (
            [
                (header::CONTENT_TYPE, image_type(bytes)),
                (header::CACHE_CONTROL, "no-cache"),
            ],
            bytes.to_vec(),
        )
            .into_response(),
    }
}

/// The media type of the photo formats Open takes, by their signatures.
fn image_type(bytes: &[u8]) -> &'static str {
    match bytes {
        [0xff, 0xd8, 0xff, ..] => "image/jpeg",
        [0x89, b'P', b'N', b'G', ..] => "image/png",
        [b'R', b'I', b'F', b'F', _, _, _, _, b'W', b'E', b'B', b'P', ..] => "image/webp",
        [b'B', b'M', ..] => "image/bmp",
        [b'I', b'I', 0x2a, 0, ..] | [b'M', b'M', 0, 0x2a, ..] => "image/tiff",
        _ => "application/octet-stream",
    }
}

#[cfg(test)]
mod tests {
    use std::io::{Read, Write};
    use std::net::SocketAddr;

    use super::*;

    /// The status line, headers (lowercased names) and body of a GET.
    struct Got {
        status: u16,
        headers: Vec<(String, String)>,
        body: Vec<u8>,
    }

    impl Got {
        fn header(&self, name: &str) -> Option<&str> {
            self.headers.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_str())
        }
    }

    /// Serves `router` on a loopback port for the test's lifetime.
    async fn serve(router: axum::Router) -> SocketAddr {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0")
            .await
            .expect("a loopback port");
        let addr = listener.local_addr().expect("its address");
        tokio::spawn(async move { axum::serve(listener, router).await });
        addr
    }

    /// A plain HTTP/1.1 GET over a blocking socket (off the runtime).
    async fn get(addr: SocketAddr, path: &str) -> Got {
        get_with(addr, path, "").await
    }

    /// The same with `headers` (each line ending in CRLF) added.
    async fn get_with(addr: SocketAddr, path: &str, headers: &str) -> Got {
        let request = format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\n{headers}Connection: close\r\n\r\n");
        let raw = tokio::task::spawn_blocking(move || {
            let mut stream = std::net::TcpStream::connect(addr).expect("connects");
            stream.write_all(request.as_bytes()).expect("sends");
            let mut raw = Vec::new();
            stream.read_to_end(&mut raw).expect("reads");
            raw
        })
        .await
        .expect("the request ran");
        let split = raw.windows(4).position(|w| w == b"\r\n\r\n").expect("a header block");
        let head = String::from_utf8(raw[..split].to_vec()).expect("ASCII headers");
        let mut lines = head.split("\r\n");
        let status = lines
            .next()
            .and_then(|l| l.split(' ').nth(1))
            .and_then(|s| s.parse().ok())
            .expect("a status line");
        let headers = lines
            .filter_map(|l| l.split_once(':'))
            .map(|(n, v)| (n.trim().to_ascii_lowercase(), v.trim().to_owned()))
            .collect::<Vec<_>>();
        let got = Got {
            status,
            headers,
            body: raw[split + 4..].to_vec(),
        };
        // Bodies come whole (content-length), never chunked: the checks below compare bytes.
        assert_eq!(
            got.header("content-length").map(|l| l.parse::<usize>().ok()),
            Some(Some(got.body.len())),
            "{path}: length"
        );
        got
    }

    #[tokio::test]
    async fn serves_the_bundle_with_its_content_types() {
        let addr = serve(router(None, open())).await;
        for (path, asset) in [("/", &INDEX), ("/app.js", &SCRIPT), ("/app.css", &STYLE)] {
            let got = get(addr, path).await;
            assert_eq!(got.status, 200, "{path}");
            assert_eq!(got.header("content-type"), Some(asset.content_type), "{path}");
            assert_eq!(got.body, asset.bytes, "{path}");
        }
        // The page loads exactly the bundle's two other files.
        let index = String::from_utf8(get(addr, "/").await.body).expect("UTF-8 HTML");
        assert!(
            index.contains("src=\"app.js\"") && index.contains("href=\"app.css\""),
            "{index}"
        );
        assert_eq!(get(addr, "/app.mjs").await.status, 404);
    }

    #[tokio::test]
    async fn serves_the_default_photo_or_404() {
        let jpeg: Arc<[u8]> = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/obama.jpg"))
            .expect("the fixture")
            .into();
        let addr = serve(router(Some(jpeg.clone()), open())).await;
        let got = get(addr, "/photo").await;
        assert_eq!((got.status, got.header("content-type")), (200, Some("image/jpeg")));
        assert_eq!(got.body, &jpeg[..]);
        let addr = serve(router(None, open())).await;
        assert_eq!(get(addr, "/photo").await.status, 404);
    }

    #[tokio::test]
    async fn with_a_token_the_photo_wants_it_and_the_page_does_not() {
        let jpeg: Arc<[u8]> = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/obama.jpg"))
            .expect("the fixture")
            .into();
        let config = crate::Config {
            token: Some("s3cret".into()),
            ..crate::Config::default()
        };
        let addr = serve(router(Some(jpeg.clone()), Bearer::new(&config).unwrap())).await;
        assert_eq!(get(addr, "/photo").await.status, 401);
        assert_eq!(
            get_with(addr, "/photo", "Authorization: Bearer wrong\r\n").await.status,
            401
        );
        let got = get_with(addr, "/photo", "Authorization: bearer s3cret\r\n").await;
        assert_eq!((got.status, got.body), (200, jpeg.to_vec()));
        assert_eq!(
            get(addr, "/").await.status,
            200,
            "the page itself carries nothing private"
        );
    }

    fn open() -> Bearer {
        Bearer::new(&crate::Config::default()).unwrap()
    }

    #[test]
    fn names_each_photo_format_by_its_signature() {
        let webp = b"RIFF\x10\0\0\0WEBPVP8 ";
        let cases: [(&[u8], &str); 7] = [
            (b"\xff\xd8\xff\xe0", "image/jpeg"),
            (b"\x89PNG\r\n\x1a\n", "image/png"),
            (webp, "image/webp"),
            (b"BM\x36\0", "image/bmp"),
            (b"II*\0", "image/tiff"),
            (b"MM\0*", "image/tiff"),
            (b"RIFF\x10\0\0\0WAVE", "application/octet-stream"),
        ];
        for (bytes, media) in cases {
            assert_eq!(image_type(bytes), media, "{bytes:?}");
        }
        assert_eq!(image_type(b""), "application/octet-stream");
    }
}
