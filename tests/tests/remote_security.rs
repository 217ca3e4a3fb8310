//! The shipped remote configuration (config/arm-zenoh.json5) on a live bridge: TLS, user
//! and password, and the two roles of its access control. Certificates come from openssl,
//! made for this test; every endpoint is on loopback.

use armd_tests::bridge::{free_port, Bridge};
use armd_tests::daemon::Armd;
use armd_tests::need::{require_for, PY_REMOTE};
use armd_tests::{bin, scratch_dir, stderr, stdout};
use serde_json::Value;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sh(dir: &Path, script: &str) {
    let o = Command::new("sh")
        .arg("-c")
        .arg(script)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{script}: {}", stderr(&o));
}

fn write_secret(path: &Path, text: &str) {
    std::fs::write(path, text).unwrap();
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).unwrap();
}

/// A CA, the bridge's certificate for 127.0.0.1, the users file, the shipped bridge
/// configuration pointing at them, and one client configuration per user.
fn credentials(test: &str) -> PathBuf {
    let dir = scratch_dir(test);
    sh(
        &dir,
        "set -e
         openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes \
           -keyout ca-key.pem -out ca.pem -days 2 -subj '/CN=armd test CA' \
           -addext basicConstraints=critical,CA:TRUE -addext keyUsage=keyCertSign,cRLSign 2>/dev/null
         openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes \
           -keyout bridge-key.pem -out bridge.csr -subj '/CN=localhost' 2>/dev/null
         printf 'subjectAltName=IP:127.0.0.1,DNS:localhost\\nbasicConstraints=CA:FALSE\\nextendedKeyUsage=serverAuth\\n' > ext.cnf
         openssl x509 -req -in bridge.csr -CA ca.pem -CAkey ca-key.pem -CAcreateserial \
           -out bridge-cert.pem -days 2 -extfile ext.cnf 2>/dev/null
         chmod 600 bridge-key.pem ca-key.pem",
    );
    write_secret(
        &dir.join("users.txt"),
        "monitor:watch-only\noperator:hands-on\n",
    );
    let shipped = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../config/arm-zenoh.json5"
    ))
    .unwrap();
    let dir_text = format!("{}/", dir.display());
    std::fs::write(
        dir.join("bridge.json5"),
        shipped.replace("/etc/armd/zenoh/", &dir_text),
    )
    .unwrap();
    let ca = dir.join("ca.pem");
    for (name, user) in [
        ("monitor", Some("watch-only")),
        ("operator", Some("hands-on")),
        ("nobody", None),
        ("wrong", Some("guess")),
    ] {
        let auth = match (name, user) {
            ("wrong", Some(p)) => {
                format!(r#"auth: {{ usrpwd: {{ user: "operator", password: "{p}" }} }},"#)
            }
            (n, Some(p)) => format!(r#"auth: {{ usrpwd: {{ user: "{n}", password: "{p}" }} }},"#),
            _ => String::new(),
        };
        let text = format!(
            r#"{{ transport: {{ link: {{ tls: {{ root_ca_certificate: "{}" }} }}, {auth} }} }}"#,
            ca.display()
        );
        write_secret(&dir.join(format!("{name}.json5")), &text);
    }
    dir
}

struct Secure {
    armd: Armd,
    bridge: Bridge,
    dir: PathBuf,
}

impl Secure {
    fn start(test: &str) -> Secure {
        let dir = credentials(test);
        let armd = Armd::start(test, &[]);
        let endpoint = format!("tls/127.0.0.1:{}", free_port());
        let config = dir.join("bridge.json5");
        let bridge = Bridge::start_at(
            &armd.prefix,
            test,
            &endpoint,
            &["--config", config.to_str().unwrap()],
        );
        Secure { armd, bridge, dir }
    }

    fn armctl(&self, user: &str, sub: &str, args: &[&str]) -> Output {
        Command::new(bin("armctl"))
            .arg(sub)
            .args(self.bridge.remote_args())
            .arg("--zenoh-config")
            .arg(self.dir.join(format!("{user}.json5")))
            .args(args)
            .output()
            .unwrap()
    }

    /// Puts `bytes` as `user`; whether the user's session saw the bridge's subscriber.
    fn put(&self, user: &str, key: &str, bytes: &[u8], wait_s: &str) -> bool {
        let hex: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
        let o = Command::new("python3")
            .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/python/remote_put.py"))
            .arg(&self.bridge.endpoint)
            .arg(self.dir.join(format!("{user}.json5")))
            .args([
                key,
                &hex,
                wait_s,
                "application/octet-stream;armd.TrajectoryPoint.v5",
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        stdout(&o).trim() == "matched"
    }

    fn local_status(&self) -> Value {
        let o = self.armd.armctl("status", &["--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        serde_json::from_str(&stdout(&o)).unwrap()
    }
}

#[test]
fn without_credentials_or_tls_nobody_connects() {
    let s = Secure::start("sec_anon");
    for user in ["nobody", "wrong"] {
        let o = s.armctl(user, "status", &[]);
        assert_eq!(o.status.code(), Some(1), "{user}: {}", stdout(&o));
        assert!(
            stderr(&o).contains("cannot open a Zenoh session"),
            "{user}: {}",
            stderr(&o)
        );
    }
    // Plain TCP to the TLS port: no session either.
    let plain = s.bridge.endpoint.replace("tls/", "tcp/");
    let o = Command::new(bin("armctl"))
        .args(["status", "--remote", &plain, "--robot", &s.bridge.robot])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    // With the operator's credentials the same endpoint works.
    let o = s.armctl("operator", "status", &["--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_monitor_watches_and_may_e_stop_but_its_commands_and_points_never_reach_the_daemon() {
    let s = Secure::start("sec_roles");
    // The monitor sees the arm.
    let st: Value =
        serde_json::from_str(&stdout(&s.armctl("monitor", "status", &["--json"]))).unwrap();
    assert_eq!(st["mode"], "disabled");
    let o = s.armctl("monitor", "watch", &["--count", "2"]);
    assert_eq!(stdout(&o).lines().count(), 2, "{}", stderr(&o));
    // Its command is refused by the bridge's access control: armd sees nothing.
    let before = s.local_status();
    let o = s.armctl("monitor", "enable", &["--timeout-ms", "1500"]);
    assert_eq!(o.status.code(), Some(1), "{}", stdout(&o));
    assert!(stderr(&o).contains("enable"), "{}", stderr(&o));
    let after = s.local_status();
    assert_eq!(after["mode"], "disabled");
    assert_eq!(
        after["ipc"]["commands_refused"],
        before["ipc"]["commands_refused"]
    );
    // The operator's works.
    let o = s.armctl("operator", "enable", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(s.local_status()["mode"], "hold");
    // A trajectory point (no token: the daemon refuses and counts it if it gets it): the
    // monitor's first, then the operator's; only the operator's is counted.
    if require_for(PY_REMOTE, "the trajectory points put from Python") {
        let key = format!("armd/{}/trajectory", s.bridge.robot);
        let mut point = vec![0u8; 104]; // ipc-types/README.md: 104 bytes
        point[8] = 1; // seq 1
                      // The bridge's subscription is not even declared to a monitor.
        assert!(
            !s.put("monitor", &key, &point, "2"),
            "a monitor saw the trajectory subscriber"
        );
        assert!(
            s.put("operator", &key, &point, "10"),
            "the operator never saw the bridge's subscriber"
        );
        let t0 = std::time::Instant::now();
        while s.local_status()["traj_rejected"] == 0 {
            assert!(
                t0.elapsed() < std::time::Duration::from_secs(10),
                "the operator's point never arrived"
            );
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        assert_eq!(
            s.local_status()["traj_rejected"],
            1,
            "the monitor's point reached the daemon"
        );
        // ROS 2's /arm/joint_trajectory on rmw_zenoh's wire (domain 0): the bridge's
        // subscription is declared to operators only.
        let ros = "0/arm/joint_trajectory/trajectory_msgs::msg::dds_::JointTrajectory_/\
                   RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e";
        assert!(
            !s.put("monitor", ros, &[], "2"),
            "a monitor saw the ROS 2 trajectory subscriber"
        );
        assert!(
            s.put("operator", ros, &[], "10"),
            "the operator never saw the bridge's ROS 2 trajectory subscriber"
        );
    }
    // E-stop is everyone's.
    let o = s.armctl("monitor", "estop", &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(s.local_status()["mode"], "e-stopped");
}

#[test]
fn a_secret_readable_by_others_is_refused_at_start() {
    let dir = credentials("sec_mode");
    let armd = Armd::start("sec_mode", &[]);
    std::fs::set_permissions(
        dir.join("users.txt"),
        std::fs::Permissions::from_mode(0o644),
    )
    .unwrap();
    let config = dir.join("bridge.json5");
    let o = Command::new(bin("arm-zenoh"))
        .args([
            "--prefix",
            &armd.prefix,
            "--config",
            config.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let users = dir.join("users.txt");
    assert!(
        stderr(&o).contains(&format!(
            "{} (the users' passwords) is readable by other users (mode 0644)",
            users.display()
        )),
        "{}",
        stderr(&o)
    );
    // A client configuration holding a password, readable by others: refused too.
    std::fs::set_permissions(
        dir.join("operator.json5"),
        std::fs::Permissions::from_mode(0o644),
    )
    .unwrap();
    let o = Command::new(bin("armctl"))
        .args(["status", "--remote", "tls/127.0.0.1:1", "--zenoh-config"])
        .arg(dir.join("operator.json5"))
        .output()
        .unwrap();
    assert!(
        stderr(&o).contains("a configuration with a password) is readable by other users"),
        "{}",
        stderr(&o)
    );
}
