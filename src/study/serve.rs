//! `pdd study serve`: the evaluators' pages from a small local HTTP/1 server (hyper, bound to
//! 127.0.0.1 unless told otherwise). Each evaluator has one link, `/e/<token>`; it shows
//! their next trial not yet answered, so a reload or a restart of the server resumes where
//! they stopped. A submitted trial is checked (every clip rated on every criterion, 0–10,
//! and only clips of that trial of that evaluator) and appended to `answers.jsonl`, flushed to
//! the disk, before the next page is sent. Clips are served at `/e/<token>/clip/<name>`,
//! only those the evaluator is shown. Anything else, a wrong token included, is 404 with no
//! data; the key is never read. On start it also writes the static version,
//! `STUDY_DIR/static/<token>/index.html` with the clips in `static/clips/`.

use super::answers::{self, Answer, ANSWERS};
use super::design::{Assignment, EvaluatorPlan};
use super::error::StudyError;
use super::pages;
use super::params::{Criterion, Design};
use super::{ASSIGNMENT, CLIPS};
use crate::error::{io_at, ParamError};
use bytes::Bytes;
use http_body_util::{BodyExt, Full};
use hyper::{Method, Request, Response, StatusCode};
use std::collections::BTreeSet;
use std::net::{IpAddr, SocketAddr};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

#[derive(Debug, Clone, PartialEq)]
pub struct ServeParams {
    pub study: PathBuf,
    /// The address to listen on (default 127.0.0.1: this machine only).
    pub bind: IpAddr,
    /// The port (default 8737; 0 picks a free one).
    pub port: u16,
}

impl ServeParams {
    pub fn new(study: PathBuf) -> Self {
        ServeParams { study, bind: IpAddr::from([127, 0, 0, 1]), port: 8737 }
    }
}

/// A submission is at most this large (bytes).
const MAX_BODY: usize = 1 << 20;

struct State {
    dir: PathBuf,
    plan: Assignment,
    criteria: Vec<Criterion>,
    /// (evaluator, trial) pairs answered in full.
    done: Mutex<BTreeSet<(String, String)>>,
}

/// The design's criteria, from the assignment (the key is not read).
fn criteria(d: Design) -> Vec<Criterion> {
    d.criteria().to_vec()
}

/// Loads the study and what was answered so far; a last line cut short by a crash is closed
/// so that the next answer starts a line of its own.
fn load(dir: &Path) -> Result<State, StudyError> {
    let plan: Assignment = crate::files::read_json_in(dir, ASSIGNMENT, "a study folder made by `pdd study clips`")?;
    let path = dir.join(ANSWERS);
    let mut done = BTreeSet::new();
    if path.is_file() {
        let bytes = std::fs::read(&path).map_err(io_at(&path))?;
        if !bytes.is_empty() && !bytes.ends_with(b"\n") {
            use std::io::Write;
            let mut f = std::fs::OpenOptions::new().append(true).open(&path).map_err(io_at(&path))?;
            f.write_all(b"\n").and_then(|_| f.sync_all()).map_err(io_at(&path))?;
        }
        let (ok, _) = answers::read(&path)?;
        let criteria = criteria(plan.design);
        for e in &plan.evaluators {
            for t in &e.trials {
                let full = t.clips.iter().all(|c| {
                    criteria
                        .iter()
                        .all(|q| ok.iter().any(|a| a.evaluator == e.evaluator && a.trial == t.trial && a.clip == c.clip && a.criterion == *q))
                });
                if full {
                    done.insert((e.evaluator.clone(), t.trial.clone()));
                }
            }
        }
    }
    Ok(State { dir: dir.to_path_buf(), criteria: criteria(plan.design), plan, done: Mutex::new(done) })
}

/// Writes STUDY_DIR/static: one page per evaluator and the clips they are shown.
pub fn write_static(dir: &Path) -> Result<PathBuf, StudyError> {
    let plan: Assignment = crate::files::read_json_in(dir, ASSIGNMENT, "a study folder made by `pdd study clips`")?;
    let root = dir.join("static");
    let clips = root.join(CLIPS);
    std::fs::create_dir_all(&clips).map_err(io_at(&clips))?;
    let mut shown = BTreeSet::new();
    for e in &plan.evaluators {
        let page_dir = root.join(&e.token);
        std::fs::create_dir_all(&page_dir).map_err(io_at(&page_dir))?;
        let path = page_dir.join("index.html");
        crate::files::write_atomic(&path, pages::static_page(e, &criteria(plan.design)).as_bytes())?;
        shown.extend(e.trials.iter().flat_map(|t| t.clips.iter().chain(&t.references)).map(|c| c.clip.clone()));
    }
    for c in shown {
        let (from, to) = (dir.join(CLIPS).join(format!("{c}.gif")), clips.join(format!("{c}.gif")));
        if !to.exists() {
            std::fs::hard_link(&from, &to).or_else(|_| std::fs::copy(&from, &to).map(|_| ())).map_err(io_at(&to))?;
        }
    }
    Ok(root)
}

fn reply(status: StatusCode, kind: &str, body: impl Into<Bytes>) -> Response<Full<Bytes>> {
    let mut r = Response::new(Full::new(body.into()));
    *r.status_mut() = status;
    let h = r.headers_mut();
    h.insert(hyper::header::CONTENT_TYPE, kind.parse().expect("a valid content type"));
    h.insert(hyper::header::CACHE_CONTROL, "no-store".parse().expect("a valid header"));
    h.insert("referrer-policy", "no-referrer".parse().expect("a valid header"));
    r
}

fn html(status: StatusCode, body: String) -> Response<Full<Bytes>> {
    reply(status, "text/html; charset=utf-8", body)
}

fn not_found() -> Response<Full<Bytes>> {
    html(StatusCode::NOT_FOUND, pages::message_page("Not found", "Open the link you were given."))
}

/// `application/x-www-form-urlencoded` pairs.
pub fn form_pairs(body: &[u8]) -> Vec<(String, String)> {
    let decode = |s: &str| -> String {
        let b = s.as_bytes();
        let mut out = Vec::with_capacity(b.len());
        let mut i = 0;
        while i < b.len() {
            match b[i] {
                b'+' => out.push(b' '),
                b'%' if i + 2 < b.len() => match u8::from_str_radix(std::str::from_utf8(&b[i + 1..i + 3]).unwrap_or("zz"), 16) {
                    Ok(v) => {
                        out.push(v);
                        i += 2;
                    }
                    Err(_) => out.push(b'%'),
                },
                c => out.push(c),
            }
            i += 1;
        }
        String::from_utf8_lossy(&out).into_owned()
    };
    String::from_utf8_lossy(body)
        .split('&')
        .filter(|p| !p.is_empty())
        .map(|p| {
            let (k, v) = p.split_once('=').unwrap_or((p, ""));
            (decode(k), decode(v))
        })
        .collect()
}

/// The answers of a submitted trial, or why it is refused.
fn submission(st: &State, e: &EvaluatorPlan, pairs: &[(String, String)]) -> Result<Vec<Answer>, String> {
    let trial = pairs.iter().find(|(k, _)| k == "trial").map(|(_, v)| v.clone()).ok_or("no trial given")?;
    let t = e.trials.iter().find(|t| t.trial == trial).ok_or("that trial is not yours")?;
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let mut out = Vec::new();
    for (k, v) in pairs.iter().filter(|(k, _)| k != "trial") {
        let mut parts = k.splitn(3, '.');
        let (Some("r"), Some(clip), Some(crit)) = (parts.next(), parts.next(), parts.next()) else { return Err(format!("unknown field {k}")) };
        let criterion = Criterion::parse(crit).filter(|c| st.criteria.contains(c)).ok_or_else(|| format!("{crit} is not asked"))?;
        if !t.clips.iter().any(|c| c.clip == clip) {
            return Err("a rating for a clip not in this trial".into());
        }
        let rating: u8 = v.trim().parse().ok().filter(|r| *r <= super::params::RATING_MAX).ok_or_else(|| format!("rating {v} is not 0 to 10"))?;
        out.push(Answer {
            evaluator: e.evaluator.clone(),
            trial: trial.clone(),
            clip: clip.into(),
            criterion,
            rating,
            simulated: false,
            received_unix_s: Some(now),
        });
    }
    for c in &t.clips {
        for q in &st.criteria {
            let n = out.iter().filter(|a| a.clip == c.clip && a.criterion == *q).count();
            if n != 1 {
                return Err(if n == 0 { "every drive needs a rating for every question".into() } else { "a question was answered twice".into() });
            }
        }
    }
    Ok(out)
}

async fn handle(st: Arc<State>, req: Request<hyper::body::Incoming>) -> Result<Response<Full<Bytes>>, std::convert::Infallible> {
    let path = req.uri().path().to_string();
    let parts: Vec<&str> = path.trim_matches('/').split('/').collect();
    let Some(e) = (parts.len() >= 2 && parts[0] == "e").then(|| st.plan.by_token(parts[1])).flatten() else { return Ok(not_found()) };
    let base = format!("/e/{}", e.token);
    let next = |st: &State| {
        let done = st.done.lock().expect("the lock is never poisoned");
        e.trials.iter().position(|t| !done.contains(&(e.evaluator.clone(), t.trial.clone())))
    };
    Ok(match (req.method(), &parts[2..]) {
        (&Method::GET, []) => match next(&st) {
            Some(i) => html(StatusCode::OK, pages::trial_page(e, i, &st.criteria, &base)),
            None => html(StatusCode::OK, pages::done_page(e)),
        },
        (&Method::GET, ["clip", name]) => {
            let (id, ext) = name.rsplit_once('.').unwrap_or((name, ""));
            let kind = match ext {
                "gif" => "image/gif",
                "png" => "image/png",
                _ => return Ok(not_found()),
            };
            if !e.trials.iter().any(|t| t.shows(id)) {
                return Ok(not_found());
            }
            match std::fs::read(st.dir.join(CLIPS).join(format!("{id}.{ext}"))) {
                Ok(b) => reply(StatusCode::OK, kind, b),
                Err(_) => not_found(),
            }
        }
        (&Method::POST, ["answer"]) => {
            let body = match http_body_util::Limited::new(req.into_body(), MAX_BODY).collect().await {
                Ok(b) => b.to_bytes(),
                Err(_) => return Ok(html(StatusCode::PAYLOAD_TOO_LARGE, pages::message_page("Too large", "The submission is too large."))),
            };
            match submission(&st, e, &form_pairs(&body)) {
                Err(why) => html(StatusCode::BAD_REQUEST, pages::message_page("Not saved", &format!("Not saved: {why}. Go back and try again."))),
                Ok(list) => {
                    let trial = list[0].trial.clone();
                    // One writer at a time: the lock is held while the answers reach the disk.
                    let mut done = st.done.lock().expect("the lock is never poisoned");
                    if done.contains(&(e.evaluator.clone(), trial.clone())) {
                        return Ok(html(
                            StatusCode::CONFLICT,
                            pages::message_page("Already saved", "This trial was saved before; reload your link to continue."),
                        ));
                    }
                    if let Err(err) = answers::append(&st.dir.join(ANSWERS), &list) {
                        return Ok(html(StatusCode::INTERNAL_SERVER_ERROR, pages::message_page("Not saved", &err.to_string())));
                    }
                    done.insert((e.evaluator.clone(), trial));
                    let mut r = reply(StatusCode::SEE_OTHER, "text/plain", "saved");
                    r.headers_mut().insert(hyper::header::LOCATION, base.parse().expect("a token is a valid header value"));
                    r
                }
            }
        }
        _ => not_found(),
    })
}

/// Serves the study until the process ends; `ready` is called with the bound address and
/// the evaluators' links once it listens.
pub fn run(p: &ServeParams, ready: impl FnOnce(SocketAddr, Vec<(String, String)>)) -> Result<(), StudyError> {
    let st = Arc::new(load(&p.study)?);
    write_static(&p.study)?;
    let rt = tokio::runtime::Builder::new_current_thread().enable_io().build().map_err(io_at(&p.study))?;
    rt.block_on(async move {
        let at = SocketAddr::new(p.bind, p.port);
        let listener = tokio::net::TcpListener::bind(at).await.map_err(|e| ParamError::new("port", format!("cannot listen on {at}: {e}")))?;
        let bound = listener.local_addr().map_err(io_at(&p.study))?;
        let links = st.plan.evaluators.iter().map(|e| (e.evaluator.clone(), format!("http://{bound}/e/{}", e.token))).collect();
        ready(bound, links);
        loop {
            let Ok((stream, _)) = listener.accept().await else { continue };
            let st = st.clone();
            tokio::task::spawn(async move {
                let service = hyper::service::service_fn(move |req| handle(st.clone(), req));
                let _ = hyper::server::conn::http1::Builder::new().serve_connection(hyper_util::rt::TokioIo::new(stream), service).await;
            });
        }
    })
}
