//! Mutual TLS between bridges (rustls with the ring provider over std `TcpStream`) and the
//! certificate generator behind `mca bridge certs`.
//!
//! Every host certificate is signed by one CA and names its host (the config's host name) as a
//! DNS subject name. The dialling bridge checks the listener's certificate against the peer's
//! host name; the listener checks the dialler's certificate chain and then that it names the host
//! the dialler claims in its `Hello`, so host `a`'s key cannot pose as host `b`.

use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use mca_config::HostTls;
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer, ServerName};
use rustls::{
    ClientConfig, ClientConnection, RootCertStore, ServerConfig, ServerConnection, StreamOwned,
};

/// A TLS setup or certificate problem, naming the file concerned.
#[derive(Debug, thiserror::Error)]
pub enum TlsError {
    /// A PEM file could not be read or holds nothing usable.
    #[error("{path}: {detail}")]
    File { path: PathBuf, detail: String },
    /// rustls refused the configuration.
    #[error("TLS setup: {0}")]
    Setup(String),
    /// A peer's certificate does not name the host it claims to be.
    #[error("certificate does not name host '{host}': {detail}")]
    Identity { host: String, detail: String },
    /// Certificate generation failed.
    #[error("generating certificates: {0}")]
    Generate(String),
}

fn file_err(path: &Path, detail: impl ToString) -> TlsError {
    TlsError::File {
        path: path.to_path_buf(),
        detail: detail.to_string(),
    }
}

fn certs(path: &Path) -> Result<Vec<CertificateDer<'static>>, TlsError> {
    let certs = CertificateDer::pem_file_iter(path)
        .map_err(|e| file_err(path, e))?
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| file_err(path, e))?;
    if certs.is_empty() {
        return Err(file_err(path, "no CERTIFICATE in this PEM file"));
    }
    Ok(certs)
}

fn key(path: &Path) -> Result<PrivateKeyDer<'static>, TlsError> {
    PrivateKeyDer::from_pem_file(path).map_err(|e| file_err(path, e))
}

fn roots(path: &Path) -> Result<Arc<RootCertStore>, TlsError> {
    let mut store = RootCertStore::empty();
    for c in certs(path)? {
        store.add(c).map_err(|e| file_err(path, e))?;
    }
    Ok(Arc::new(store))
}

// rustls 0.23.48 deprecates the ring provider because it lacks post-quantum key exchange; the
// aws-lc-rs provider that has it needs cmake and a C toolchain to build, which this project
// avoids. Classical ECDHE with TLS 1.3 is what the bridge uses until then.
#[allow(deprecated)]
fn provider() -> Arc<rustls::crypto::CryptoProvider> {
    Arc::new(rustls::crypto::ring::default_provider())
}

/// Both sides' rustls configurations of one host, loaded once.
#[derive(Clone)]
pub struct TlsContext {
    server: Arc<ServerConfig>,
    client: Arc<ClientConfig>,
}

/// A TLS stream, either side.
pub type ServerStream = StreamOwned<ServerConnection, TcpStream>;
pub type ClientStream = StreamOwned<ClientConnection, TcpStream>;

impl TlsContext {
    /// Loads the CA, certificate and key named in the host's config.
    pub fn load(files: &HostTls) -> Result<TlsContext, TlsError> {
        let roots = roots(&files.ca)?;
        let chain = certs(&files.cert)?;
        let key = key(&files.key)?;
        let verifier =
            rustls::server::WebPkiClientVerifier::builder_with_provider(roots.clone(), provider())
                .build()
                .map_err(|e| TlsError::Setup(e.to_string()))?;
        let server = ServerConfig::builder_with_provider(provider())
            .with_safe_default_protocol_versions()
            .map_err(|e| TlsError::Setup(e.to_string()))?
            .with_client_cert_verifier(verifier)
            .with_single_cert(chain.clone(), key.clone_key())
            .map_err(|e| file_err(&files.cert, e))?;
        let client = ClientConfig::builder_with_provider(provider())
            .with_safe_default_protocol_versions()
            .map_err(|e| TlsError::Setup(e.to_string()))?
            .with_root_certificates(roots)
            .with_client_auth_cert(chain, key)
            .map_err(|e| file_err(&files.cert, e))?;
        Ok(TlsContext {
            server: Arc::new(server),
            client: Arc::new(client),
        })
    }

    /// Wraps an accepted socket; the handshake runs on first read or write.
    pub fn accept(&self, tcp: TcpStream) -> Result<ServerStream, TlsError> {
        let conn = ServerConnection::new(self.server.clone())
            .map_err(|e| TlsError::Setup(e.to_string()))?;
        Ok(StreamOwned::new(conn, tcp))
    }

    /// Wraps a dialled socket to the bridge of host `peer`.
    pub fn connect(&self, peer: &str, tcp: TcpStream) -> Result<ClientStream, TlsError> {
        let name = ServerName::try_from(peer.to_string()).map_err(|e| TlsError::Identity {
            host: peer.into(),
            detail: e.to_string(),
        })?;
        let conn = ClientConnection::new(self.client.clone(), name)
            .map_err(|e| TlsError::Setup(e.to_string()))?;
        Ok(StreamOwned::new(conn, tcp))
    }
}

/// Checks that the dialler's (already chain-verified) certificate names `host`.
pub fn check_peer_identity(conn: &ServerConnection, host: &str) -> Result<(), TlsError> {
    let id = |detail: &str| TlsError::Identity {
        host: host.into(),
        detail: detail.into(),
    };
    let cert = conn
        .peer_certificates()
        .and_then(|c| c.first())
        .ok_or_else(|| id("no client certificate"))?;
    let ee = webpki::EndEntityCert::try_from(cert).map_err(|e| id(&e.to_string()))?;
    let name = ServerName::try_from(host).map_err(|e| id(&e.to_string()))?;
    ee.verify_is_valid_for_subject_name(&name)
        .map_err(|e| id(&e.to_string()))
}

/// Writes `ca.pem` plus `HOST.pem` and `HOST.key` for every host into `dir`. Keys are written
/// owner-readable only.
pub fn generate(dir: &Path, hosts: &[String]) -> Result<Vec<PathBuf>, TlsError> {
    use rcgen::{
        BasicConstraints, CertificateParams, DnType, ExtendedKeyUsagePurpose, IsCa, Issuer,
        KeyPair, KeyUsagePurpose,
    };
    let g = |e: rcgen::Error| TlsError::Generate(e.to_string());
    std::fs::create_dir_all(dir).map_err(|e| file_err(dir, e))?;
    let mut ca_params = CertificateParams::new(Vec::<String>::new()).map_err(g)?;
    ca_params.is_ca = IsCa::Ca(BasicConstraints::Unconstrained);
    ca_params
        .distinguished_name
        .push(DnType::CommonName, "mca bridge CA");
    ca_params.key_usages = vec![
        KeyUsagePurpose::KeyCertSign,
        KeyUsagePurpose::CrlSign,
        KeyUsagePurpose::DigitalSignature,
    ];
    let ca_key = KeyPair::generate().map_err(g)?;
    let ca_cert = ca_params.self_signed(&ca_key).map_err(g)?;
    let issuer = Issuer::new(ca_params, ca_key);
    let mut written = Vec::new();
    let write = |name: String,
                 text: String,
                 secret: bool,
                 written: &mut Vec<PathBuf>|
     -> Result<(), TlsError> {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(|e| file_err(&path, e))?;
        if secret {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600))
                .map_err(|e| file_err(&path, e))?;
        }
        written.push(path);
        Ok(())
    };
    write("ca.pem".into(), ca_cert.pem(), false, &mut written)?;
    for h in hosts {
        let mut p = CertificateParams::new(vec![h.clone()]).map_err(g)?;
        p.distinguished_name.push(DnType::CommonName, h.as_str());
        p.extended_key_usages = vec![
            ExtendedKeyUsagePurpose::ServerAuth,
            ExtendedKeyUsagePurpose::ClientAuth,
        ];
        p.key_usages = vec![KeyUsagePurpose::DigitalSignature];
        let key = KeyPair::generate().map_err(g)?;
        let cert = p.signed_by(&key, &issuer).map_err(g)?;
        write(format!("{h}.pem"), cert.pem(), false, &mut written)?;
        write(format!("{h}.key"), key.serialize_pem(), true, &mut written)?;
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{Read, Write};
    use std::net::TcpListener;

    fn files(dir: &Path, host: &str) -> HostTls {
        HostTls {
            ca: dir.join("ca.pem"),
            cert: dir.join(format!("{host}.pem")),
            key: dir.join(format!("{host}.key")),
        }
    }

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("mca-bridge-tls-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    /// Runs one handshake: server with `srv`, client with `cli` dialling `peer`; returns the
    /// server's view (identity check for `claimed`) and the client's.
    fn handshake(
        srv: &TlsContext,
        cli: &TlsContext,
        peer: &str,
        claimed: &str,
    ) -> (Result<(), String>, Result<(), String>) {
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = l.local_addr().unwrap();
        let srv = srv.clone();
        let claimed = claimed.to_string();
        let t = std::thread::spawn(move || -> Result<(), String> {
            let (tcp, _) = l.accept().map_err(|e| e.to_string())?;
            let mut s = srv.accept(tcp).map_err(|e| e.to_string())?;
            let mut b = [0u8; 2];
            s.read_exact(&mut b).map_err(|e| e.to_string())?;
            check_peer_identity(&s.conn, &claimed).map_err(|e| e.to_string())?;
            s.write_all(b"ok").map_err(|e| e.to_string())
        });
        let tcp = TcpStream::connect(addr).unwrap();
        let client = (|| -> Result<(), String> {
            let mut c = cli.connect(peer, tcp).map_err(|e| e.to_string())?;
            c.write_all(b"hi").map_err(|e| e.to_string())?;
            let mut b = [0u8; 2];
            c.read_exact(&mut b).map_err(|e| e.to_string())
        })();
        (t.join().unwrap(), client)
    }

    #[test]
    fn hosts_of_one_ca_authenticate_each_other() {
        let d = tmp("good");
        generate(&d, &["a".into(), "b".into()]).unwrap();
        let (a, b) = (
            TlsContext::load(&files(&d, "a")).unwrap(),
            TlsContext::load(&files(&d, "b")).unwrap(),
        );
        let (s, c) = handshake(&b, &a, "b", "a");
        assert_eq!(s, Ok(()));
        assert_eq!(c, Ok(()));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_certificate_of_another_ca_is_refused() {
        let (d1, d2) = (tmp("ca1"), tmp("ca2"));
        generate(&d1, &["a".into(), "b".into()]).unwrap();
        generate(&d2, &["a".into()]).unwrap();
        let b = TlsContext::load(&files(&d1, "b")).unwrap();
        let rogue = TlsContext::load(&files(&d2, "a")).unwrap();
        let (s, c) = handshake(&b, &rogue, "b", "a");
        assert!(s.is_err(), "server accepted a foreign certificate");
        assert!(c.is_err());
        let _ = (std::fs::remove_dir_all(&d1), std::fs::remove_dir_all(&d2));
    }

    #[test]
    fn a_host_cannot_claim_another_hosts_name() {
        let d = tmp("claim");
        generate(&d, &["a".into(), "b".into(), "c".into()]).unwrap();
        let (b, c) = (
            TlsContext::load(&files(&d, "b")).unwrap(),
            TlsContext::load(&files(&d, "c")).unwrap(),
        );
        let (s, _) = handshake(&b, &c, "b", "a");
        let e = s.unwrap_err();
        assert!(e.contains("does not name host 'a'"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_missing_file_is_named() {
        let d = tmp("missing");
        let e = TlsContext::load(&files(&d, "x")).err().unwrap().to_string();
        assert!(e.contains("ca.pem"), "{e}");
    }
}
