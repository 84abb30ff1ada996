//! The dashboard in a real browser: Debian's chromium, headless, driven through its
//! chromedriver by thirtyfour, against a whole platform. A user sets the token, has a bad
//! override refused beside its field, submits a group of two seeds of a short config
//! through the form and watches both finish with their curves drawn, compares them with a
//! band, evaluates and deploys a checkpoint and tries an Act, replays an episode of it
//! frame by frame, and fills a baseline's cell of a paper's table. Every page is screenshotted
//! (under `target/browser-screenshots/`), checked by axe-core (no serious or critical
//! violation) and walked with Tab (every visible control reachable from the keyboard).
//!
//! Without `chromedriver` on the PATH the test says it skipped; `ACTUATE_BROWSER_TESTS=
//! require` (CI sets it) makes that a failure.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use actuate_e2e::{TOKEN, start};
use serde_json::Value;
use thirtyfour::prelude::*;

/// A short sorting PPO job: two seeds of it train in seconds.
const JOB: &str = r#"algorithm = "ppo"
name = "browser"
total_steps = 512
checkpoint_every_steps = 256
[env]
task = "sorting"
scenario = "sorting-table1.toml"
num_envs = 1
[ppo]
n_steps = 128
batch_size = 64
n_epochs = 1
pi_hidden = [16]
vf_hidden = [16]
[eval]
episodes = 1
every_steps = 128
"#;

/// chromedriver on a free port; killed on drop.
struct Driver {
    child: Child,
    url: String,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn chromedriver() -> Option<Driver> {
    let required = std::env::var("ACTUATE_BROWSER_TESTS").is_ok_and(|v| v == "require");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port");
    match Command::new("chromedriver")
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
    {
        Ok(child) => Some(Driver {
            child,
            url: format!("http://127.0.0.1:{port}"),
        }),
        Err(e) if !required => {
            eprintln!(
                "skipped: no chromedriver ({e}); apt-get install chromium chromium-driver to run the browser tests"
            );
            None
        }
        Err(e) => panic!("ACTUATE_BROWSER_TESTS=require, but chromedriver does not start: {e}"),
    }
}

async fn browser(driver: &Driver) -> WebDriver {
    let mut caps = DesiredCapabilities::chrome();
    let profile = tempfile::tempdir().unwrap().keep();
    for arg in [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-quic",
        "--no-first-run",
        "--window-size=1280,1000",
    ] {
        caps.add_arg(arg).unwrap();
    }
    caps.add_arg(&format!("--user-data-dir={}", profile.display()))
        .unwrap();
    if std::path::Path::new("/usr/bin/chromium").exists() {
        caps.set_binary("/usr/bin/chromium").unwrap();
    }
    // chromedriver takes a moment to listen.
    let started = Instant::now();
    loop {
        match WebDriver::new(&driver.url, caps.clone()).await {
            Ok(d) => return d,
            Err(e) if started.elapsed() < Duration::from_secs(20) => {
                let _ = e;
                tokio::time::sleep(Duration::from_millis(200)).await;
            }
            Err(e) => panic!("no browser session: {e}"),
        }
    }
}

fn shots() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/browser-screenshots");
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Waits until `script` (a JS expression) is truthy, up to `secs`.
async fn until(d: &WebDriver, script: &str, secs: u64, what: &str) {
    let started = Instant::now();
    loop {
        let ret = d
            .execute(format!("return !!({script});"), vec![])
            .await
            .unwrap();
        if ret.json().as_bool() == Some(true) {
            return;
        }
        if started.elapsed() > Duration::from_secs(secs) {
            let shot = shots().join(format!("timeout-{}.png", what.replace(' ', "-")));
            let _ = d.screenshot(&shot).await;
            panic!(
                "{what}: not true after {secs} s ({script}); screenshot {}",
                shot.display()
            );
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// What `script` (a function body) returns.
async fn js(d: &WebDriver, script: &str) -> Value {
    d.execute(script, vec![]).await.unwrap().json().clone()
}

async fn text(d: &WebDriver, css: &str) -> String {
    d.find(By::Css(css)).await.unwrap().text().await.unwrap()
}

/// axe-core over the page: no serious or critical violation.
async fn accessible(d: &WebDriver, page: &str) {
    let Some(path) = actuate_dashboard::assets::AXE_CORE else {
        panic!("the dashboard was built without npm: no axe-core to check {page} with");
    };
    let axe = std::fs::read_to_string(path).unwrap();
    d.execute(axe, vec![]).await.unwrap();
    let ret = d
        .execute_async(
            "const done = arguments[arguments.length - 1];
             axe.run(document, { resultTypes: ['violations'] })
               .then(r => done(r.violations.filter(v => v.impact === 'serious' || v.impact === 'critical')
                 .map(v => ({ id: v.id, help: v.help, nodes: v.nodes.slice(0, 3).map(n => n.html) }))))
               .catch(e => done([{ id: 'axe-error', help: String(e), nodes: [] }]));",
            vec![],
        )
        .await
        .unwrap();
    let violations = ret.json().as_array().cloned().unwrap_or_default();
    assert!(
        violations.is_empty(),
        "{page}: axe-core finds {violations:#?}"
    );
}

/// Tab from the top of the page reaches every visible, enabled control.
async fn keyboard_reachable(d: &WebDriver, page: &str) {
    let count = d
        .execute(
            "const all = [...document.querySelectorAll('a[href], button, input, select, textarea, summary, [tabindex]')]
               .filter(e => !e.disabled && e.tabIndex >= 0 && e.getClientRects().length > 0
                 && getComputedStyle(e).visibility !== 'hidden' && !e.closest('dialog:not([open]), [hidden]'));
             all.forEach((e, i) => e.dataset.tabProbe = String(i));
             document.activeElement?.blur();
             window.scrollTo(0, 0);
             return all.length;",
            vec![],
        )
        .await
        .unwrap()
        .json()
        .as_u64()
        .unwrap();
    let body = d.find(By::Tag("body")).await.unwrap();
    let mut reached = std::collections::BTreeSet::new();
    for _ in 0..(count + 10) {
        body.send_keys(Key::Tab).await.unwrap();
        let probe = d
            .execute(
                "return document.activeElement?.dataset.tabProbe ?? null;",
                vec![],
            )
            .await
            .unwrap();
        if let Some(i) = probe.json().as_str() {
            reached.insert(i.parse::<u64>().unwrap());
        }
        if reached.len() as u64 == count {
            break;
        }
    }
    let missed: Vec<u64> = (0..count).filter(|i| !reached.contains(i)).collect();
    if !missed.is_empty() {
        let html = d
            .execute(
                "return arguments[0].map(i => document.querySelector(`[data-tab-probe=\"${i}\"]`)?.outerHTML.slice(0, 120));",
                vec![serde_json::json!(missed)],
            )
            .await
            .unwrap();
        panic!("{page}: Tab does not reach {}", html.json());
    }
}

/// Screenshot, accessibility and keyboard checks of the page shown.
async fn check_page(d: &WebDriver, name: &str) {
    d.screenshot(&shots().join(format!("{name}.png")))
        .await
        .unwrap();
    accessible(d, name).await;
    keyboard_reachable(d, name).await;
}

async fn set_field(d: &WebDriver, id: &str, value: &str) {
    // Large values (a config) are set directly, as a paste would; typing is for short ones.
    d.execute(
        "const e = document.getElementById(arguments[0]); e.value = arguments[1]; e.dispatchEvent(new Event('input', {bubbles: true}));",
        vec![Value::from(id), Value::from(value)],
    )
    .await
    .unwrap();
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_user_submits_watches_compares_evaluates_deploys_and_replays_in_the_browser() {
    let Some(driver) = chromedriver() else { return };
    let p = start(8 << 20).await;
    let d = browser(&driver).await;
    let url = |path: &str| format!("{}{path}", p.url);

    // The empty list, then the token entered once (kept in sessionStorage only).
    d.goto(url("/runs")).await.unwrap();
    until(
        &d,
        "document.documentElement.dataset.js === 'ready'",
        10,
        "the script runs",
    )
    .await;
    assert!(text(&d, "main").await.contains("No runs yet"));
    check_page(&d, "runs-empty").await;
    d.find(By::Id("token-button"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    d.find(By::Id("token-input"))
        .await
        .unwrap()
        .send_keys(TOKEN)
        .await
        .unwrap();
    d.find(By::Css("#token-dialog button[value=save]"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    assert_eq!(text(&d, "#token-state").await, "token set");

    // A bad override is refused beside its field, and nothing is recorded.
    d.goto(url("/submit")).await.unwrap();
    until(
        &d,
        "document.documentElement.dataset.js === 'ready'",
        10,
        "the submit page's script",
    )
    .await;
    check_page(&d, "submit").await;
    set_field(&d, "f-config_toml", JOB).await;
    let hint = text(&d, "#config-hint").await;
    assert!(
        hint.starts_with("Edited"),
        "the edited TOML is no longer the file: {hint}"
    );
    set_field(&d, "f-overrides", "ppo.learning_rat=1e-4").await;
    d.find(By::Id("check-button"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    until(
        &d,
        "document.getElementById('e-overrides').textContent.length > 0",
        20,
        "the override's error",
    )
    .await;
    let error = text(&d, "#e-overrides").await;
    assert!(error.starts_with("overrides[0]"), "{error}");
    let invalid = d
        .find(By::Id("f-overrides"))
        .await
        .unwrap()
        .attr("aria-invalid")
        .await
        .unwrap();
    assert_eq!(invalid.as_deref(), Some("true"));
    d.screenshot(&shots().join("submit-refused.png"))
        .await
        .unwrap();
    let runs: Value = reqwest::get(url("/api/v1/runs"))
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(runs["total"], 0, "nothing half-submitted");

    // Checked, then submitted as a group of two seeds.
    set_field(&d, "f-overrides", "ppo.learning_rate=1e-4").await;
    set_field(&d, "f-seeds", "0-1").await;
    d.find(By::Id("check-button"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    until(
        &d,
        "!document.getElementById('resolved').hidden",
        20,
        "the resolved config",
    )
    .await;
    let command = text(&d, "#resolved-command").await;
    assert!(
        command.contains("actuate train") && command.contains("ppo.learning_rate=1e-4"),
        "{command}"
    );
    d.find(By::Id("submit-button"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    until(
        &d,
        "location.pathname.startsWith('/runs')",
        20,
        "the submitted group",
    )
    .await;
    let page_url = d.current_url().await.unwrap();
    let group = page_url
        .query_pairs()
        .find(|(k, _)| k == "group")
        .map(|(_, v)| v.into_owned())
        .expect("the group's list");
    // Both finish; the list follows them live.
    until(
        &d,
        "document.querySelectorAll('.status-succeeded').length === 2",
        240,
        "both seeds succeed",
    )
    .await;
    check_page(&d, "runs-group").await;
    let runs: Value = reqwest::get(url(&format!("/api/v1/runs?group={group}")))
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    let ids: Vec<i64> = runs["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["run_id"].as_i64().unwrap())
        .collect();
    assert_eq!(ids.len(), 2);

    // A run's page: its curves drawn.
    d.goto(url(&format!("/runs/{}", ids[0]))).await.unwrap();
    until(
        &d,
        "document.querySelector('main').dataset.chartsReady === 'true'",
        20,
        "the run's charts",
    )
    .await;
    until(
        &d,
        "document.querySelectorAll('.plot canvas').length >= 2",
        10,
        "canvases",
    )
    .await;
    check_page(&d, "run").await;

    // Evaluate a checkpoint: the result appears, and in the table.
    set_field(&d, "ev-episodes", "x").await;
    d.find(By::Css("#evaluate-form button[type=submit]"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    assert!(
        text(&d, "#ev-e-episodes").await.starts_with("episodes"),
        "a bad count named"
    );
    set_field(&d, "ev-episodes", "2").await;
    d.find(By::Css("#evaluate-form button[type=submit]"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    until(
        &d,
        "document.getElementById('evaluate-table')",
        120,
        "the evaluation",
    )
    .await;
    assert!(text(&d, "#evaluate-table").await.contains("mean_return"));
    // Deploy it and act once on an observation of its space.
    d.find(By::Css("#deploy-form button[type=submit]"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    until(
        &d,
        "!document.getElementById('act-panel').hidden",
        30,
        "the deployed policy",
    )
    .await;
    assert!(
        text(&d, "#deploy-message")
            .await
            .contains("Deployed as policy")
    );
    d.find(By::Id("act-button"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    until(
        &d,
        "!document.getElementById('act-result').hidden",
        20,
        "the action",
    )
    .await;
    let rows = d
        .find_all(By::Css("#act-result tbody tr"))
        .await
        .unwrap()
        .len();
    assert!(rows > 0);
    d.screenshot(&shots().join("run-evaluated-deployed.png"))
        .await
        .unwrap();
    let checkpoint = js(&d, "return document.getElementById('dp-checkpoint').value;").await;
    let checkpoint = checkpoint.as_str().unwrap().to_string();

    // Replay an episode of that checkpoint (the policy just deployed drives it) and step
    // through its frames with the buttons and the keys.
    // The run page's link carries the run's scenario (`sorting-table1`).
    d.find(By::Css(format!("a[href$='checkpoint_id={checkpoint}']")))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    until(&d, "location.pathname === '/replay'", 10, "the replay page").await;
    assert!(
        d.current_url()
            .await
            .unwrap()
            .query()
            .unwrap()
            .contains("scenario=sorting-table1"),
        "the run's scenario"
    );
    until(
        &d,
        "document.getElementById('player').dataset.ready",
        90,
        "the replayed episode",
    )
    .await;
    assert_eq!(
        js(
            &d,
            "return document.getElementById('player').dataset.ready;"
        )
        .await,
        "true",
        "{}",
        text(&d, "#replay-status").await
    );
    let steps: usize = js(
        &d,
        "return document.querySelectorAll('#r-table tbody tr').length;",
    )
    .await
    .as_u64()
    .unwrap() as usize;
    assert!(steps > 3, "an episode of {steps} steps");
    check_page(&d, "replay").await;
    let caption = || async { text(&d, "#r-caption").await };
    assert!(
        caption().await.starts_with("step 1 of"),
        "{}",
        caption().await
    );
    d.find(By::Id("r-next"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    assert!(caption().await.starts_with("step 2 of"));
    let body = d.find(By::Tag("body")).await.unwrap();
    d.execute("document.activeElement.blur();", vec![])
        .await
        .unwrap();
    body.send_keys(Key::Right).await.unwrap();
    assert!(caption().await.starts_with("step 3 of"));
    body.send_keys(Key::End).await.unwrap();
    assert!(caption().await.starts_with(&format!("step {steps} of")));
    until(
        &d,
        &format!("location.search.includes('step={steps}')"),
        5,
        "the step in the URL",
    )
    .await;
    body.send_keys(Key::Home).await.unwrap();
    assert!(caption().await.starts_with("step 1 of"));
    let frame_1 = js(&d, "return document.getElementById('r-frame').src;").await;
    d.find(By::Id("r-play"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    until(
        &d,
        "!document.getElementById('r-caption').textContent.startsWith('step 1 ')",
        10,
        "playing",
    )
    .await;
    d.find(By::Id("r-play"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    let frame_n = js(&d, "return document.getElementById('r-frame').src;").await;
    assert!(
        frame_1
            .as_str()
            .unwrap()
            .starts_with("data:image/png;base64,")
    );
    assert_ne!(frame_1, frame_n, "the frames change as it plays");
    d.screenshot(&shots().join("replay-stepped.png"))
        .await
        .unwrap();
    // Its trace as JSONL, the same steps.
    let href = js(&d, "return document.getElementById('r-download').href;").await;
    let trace = reqwest::get(href.as_str().unwrap())
        .await
        .unwrap()
        .text()
        .await
        .unwrap();
    let lines: Vec<Value> = trace
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), steps);
    assert!(lines[0]["reward"].is_number() && lines[0].get("png_base64").is_none());
    // A bad seed is refused beside its field.
    d.goto(url("/replay?task=sorting&seed=x&driver=zero"))
        .await
        .unwrap();
    assert!(text(&d, "#e-seed").await.starts_with("seed:"));
    let invalid = d
        .find(By::Id("r-seed"))
        .await
        .unwrap()
        .attr("aria-invalid")
        .await
        .unwrap();
    assert_eq!(invalid.as_deref(), Some("true"));

    // The two seeds as a band.
    d.goto(url(&format!("/compare?groups={group}")))
        .await
        .unwrap();
    until(
        &d,
        "document.querySelector('main').dataset.chartsReady === 'true'",
        20,
        "the comparison's charts",
    )
    .await;
    let band = d
        .execute(
            "return JSON.parse(document.getElementById('compare-data').textContent)
               .some(c => c.lines.some(l => Array.isArray(l.lo) && l.n.some(n => n === 2)));",
            vec![],
        )
        .await
        .unwrap();
    assert_eq!(band.json(), &Value::Bool(true), "a band over both seeds");
    check_page(&d, "compare").await;
    d.find(By::Id("c-seeds"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    until(
        &d,
        "location.search.includes('seeds=1')",
        5,
        "the seeds toggle in the URL",
    )
    .await;
    d.screenshot(&shots().join("compare-seeds.png"))
        .await
        .unwrap();

    // The papers' tables: a baseline evaluated on demand fills its cell.
    d.goto(url("/evaluations?task=insertion")).await.unwrap();
    let buttons = "document.querySelectorAll('button.evaluate[data-controller=scripted]').length";
    let before = js(&d, &format!("return {buttons};")).await;
    assert_eq!(
        before,
        Value::from(10),
        "every column of the scripted row is empty"
    );
    d.find(By::Css("button.evaluate[data-controller=scripted]"))
        .await
        .unwrap()
        .click()
        .await
        .unwrap();
    until(&d, &format!("{buttons} === 9"), 120, "the baseline's cell").await;
    let cell = text(&d, "tr.baseline td.num:not(.muted)").await;
    assert!(cell.contains('['), "a rate with its interval: {cell}");
    check_page(&d, "evaluations").await;

    // Errors are pages with their status, reachable too.
    d.goto(url("/runs/999999")).await.unwrap();
    check_page(&d, "not-found").await;

    // Dark mode (prefers-color-scheme): the same checks, contrast included.
    d.cdp()
        .send_raw(
            "Emulation.setEmulatedMedia",
            serde_json::json!({"features": [{"name": "prefers-color-scheme", "value": "dark"}]}),
        )
        .await
        .unwrap();
    d.goto(url("/evaluations?task=singulation")).await.unwrap();
    let dark = js(
        &d,
        "return matchMedia('(prefers-color-scheme: dark)').matches \
         && getComputedStyle(document.body).backgroundColor;",
    )
    .await;
    assert_eq!(dark, Value::from("rgb(21, 24, 28)"), "the dark palette");
    check_page(&d, "evaluations-dark").await;
    d.goto(url(&format!("/runs?group={group}"))).await.unwrap();
    check_page(&d, "runs-dark").await;

    // A phone-sized window: nothing wider than the page but the tables' own scrolling.
    d.set_window_rect(0, 0, 390, 844).await.unwrap();
    for (page, name) in [
        (format!("/runs?group={group}"), "runs-narrow"),
        (
            "/evaluations?task=insertion".to_string(),
            "evaluations-narrow",
        ),
        (format!("/runs/{}", ids[0]), "run-narrow"),
    ] {
        d.goto(url(&page)).await.unwrap();
        let wide = js(
            &d,
            "return document.documentElement.scrollWidth <= window.innerWidth + 1;",
        )
        .await;
        check_page(&d, name).await;
        let culprits = js(&d, "return [...document.querySelectorAll('body *')].filter(e => e.getBoundingClientRect().right > window.innerWidth + 1).slice(0, 8).map(e => e.tagName + '#' + e.id + '.' + e.className + ' ' + Math.round(e.getBoundingClientRect().right));").await;
        assert_eq!(
            wide,
            Value::Bool(true),
            "{name}: the page scrolls sideways: {culprits}"
        );
    }

    d.quit().await.unwrap();
}
