//! A one-node Slurm on localhost for `cargo xtask cluster-test`: Debian's packages
//! (`slurm-wlm`, `munge`), a configuration of our own in the test's folder (no cgroups:
//! `proctrack/linuxproc`, `task/none`; the node as `slurmd -C` sees it), and the three
//! daemons (`munged`, `slurmctld`, `slurmd`) run in the foreground as our children, so
//! that [`Cluster`] stops exactly the processes it started. Nothing under `/etc` changes:
//! the Slurm commands find the configuration through `SLURM_CONF`, and the daemons
//! listen on ports free when the cluster starts, so a Slurm the machine already runs,
//! or a second test in another checkout, is left alone.

use anyhow::{Context, Result, bail};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Seconds between a job's SIGTERM and its SIGKILL (Slurm's `KillWait`, default 30).
pub const KILL_WAIT_S: u64 = 5;

/// The programs the test runs, and the package that holds each.
const PROGRAMS: [(&str, &str); 7] = [
    ("munged", "munge"),
    ("slurmctld", "slurmctld"),
    ("slurmd", "slurmd"),
    ("sbatch", "slurm-client"),
    ("squeue", "slurm-client"),
    ("scontrol", "slurm-client"),
    ("scancel", "slurm-client"),
];

/// Installs Debian's Slurm and MUNGE unless every program is already on the `PATH`.
/// Returns whether it installed anything.
pub fn install() -> Result<bool> {
    let missing: Vec<&str> = PROGRAMS.iter().filter(|(p, _)| which(p).is_none()).map(|(p, _)| *p).collect();
    if missing.is_empty() {
        return Ok(false);
    }
    let apt = |args: &[&str]| {
        Command::new("apt-get")
            .args(args)
            .env("DEBIAN_FRONTEND", "noninteractive")
            .stdout(Stdio::null())
            .status()
            .context("cannot run apt-get (this test needs Debian's packages)")
    };
    let install = ["install", "-y", "--no-install-recommends", "slurm-wlm", "munge"];
    let mut status = apt(&install)?;
    if !status.success() {
        // a machine that has never fetched the package lists
        apt(&["update"])?;
        status = apt(&install)?;
    }
    if !status.success() {
        bail!("apt-get install slurm-wlm munge failed ({status}); missing: {}", missing.join(", "));
    }
    let still: Vec<&str> = PROGRAMS.iter().filter(|(p, _)| which(p).is_none()).map(|(p, _)| *p).collect();
    if !still.is_empty() {
        bail!("installed slurm-wlm and munge, but {} are still missing", still.join(", "));
    }
    Ok(true)
}

/// The program's path, searched in `PATH` and the system's `sbin` folders.
fn which(program: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .chain(["/usr/sbin", "/sbin"].map(PathBuf::from))
        .map(|dir| dir.join(program))
        .find(|p| p.is_file())
}

fn program(name: &str) -> Result<PathBuf> {
    which(name).with_context(|| format!("{name} is not installed"))
}

/// A running one-node cluster. Dropping it cancels what is still queued and stops the
/// daemons it started, newest first.
#[derive(Debug)]
pub struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
    /// The node line of `slurm.conf`, from `slurmd -C`.
    pub node: String,
    daemons: Vec<(&'static str, Child)>,
}

impl Cluster {
    /// Writes a fresh configuration into `dir` (whatever an earlier run left there is
    /// removed, after stopping any of its daemons still alive) and starts the daemons.
    pub fn start(dir: &Path) -> Result<Cluster> {
        stop_stale(dir);
        if dir.exists() {
            std::fs::remove_dir_all(dir).with_context(|| format!("cannot clear {}", dir.display()))?;
        }
        for sub in ["munge", "state", "spool", "log"] {
            std::fs::create_dir_all(dir.join(sub)).with_context(|| format!("cannot create {}", dir.display()))?;
        }
        let conf = dir.join("slurm.conf");
        let node = node_line()?;
        std::fs::write(&conf, config(dir, &node, free_ports()?))
            .with_context(|| format!("cannot write {}", conf.display()))?;
        let mut cluster = Cluster { dir: dir.to_path_buf(), conf, node, daemons: Vec::new() };
        cluster.start_munge()?;
        let conf_arg = cluster.conf.to_string_lossy().into_owned();
        // -c: no job state from an earlier run; -D: in the foreground, as our child
        cluster.spawn("slurmctld", &program("slurmctld")?, &["-D", "-c", "-f", &conf_arg])?;
        cluster.spawn("slurmd", &program("slurmd")?, &["-D", "-f", &conf_arg])?;
        cluster.wait_for("the node to be idle", Duration::from_secs(60), |c| {
            Ok(c.output("sinfo", &["-h", "-o", "%T"])?.trim() == "idle")
        })?;
        Ok(cluster)
    }

    /// `munged` as the `munge` user, with a key of its own and its socket in our folder.
    fn start_munge(&mut self) -> Result<()> {
        let dir = self.dir.join("munge");
        let mut key = vec![0u8; 1024];
        std::fs::File::open("/dev/urandom")
            .and_then(|mut f| f.read_exact(&mut key))
            .context("cannot read /dev/urandom for a MUNGE key")?;
        let key_file = dir.join("munge.key");
        std::fs::write(&key_file, key).context("cannot write the MUNGE key")?;
        let uid = id("-u")?;
        let gid = id("-g")?;
        use std::os::unix::fs::PermissionsExt;
        std::os::unix::fs::chown(&dir, Some(uid), Some(gid)).context("cannot give the MUNGE folder to munge")?;
        std::os::unix::fs::chown(&key_file, Some(uid), Some(gid)).context("cannot give the MUNGE key to munge")?;
        std::fs::set_permissions(&key_file, std::fs::Permissions::from_mode(0o400))?;
        // munged wants its socket's folder searchable by everyone, and no more
        std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o711))?;
        let path = |name: &str| format!("{}", dir.join(name).display());
        let munged = program("munged")?.to_string_lossy().into_owned();
        let args = [
            "--reuid=munge",
            "--regid=munge",
            "--clear-groups",
            &munged,
            "-F",
            &format!("--socket={}", path("socket")),
            &format!("--key-file={}", path("munge.key")),
            &format!("--pid-file={}", path("munged.pid")),
            &format!("--log-file={}", path("munged.log")),
            &format!("--seed-file={}", path("munged.seed")),
        ];
        self.spawn("munged", &program("setpriv")?, &args)?;
        let socket = dir.join("socket");
        self.wait_for("munged's socket", Duration::from_secs(20), |_| Ok(socket.exists()))
    }

    fn spawn(&mut self, name: &'static str, exe: &Path, args: &[&str]) -> Result<()> {
        let log = self.dir.join("log").join(format!("{name}.out"));
        let out = std::fs::File::create(&log).with_context(|| format!("cannot create {}", log.display()))?;
        let child = Command::new(exe)
            .args(args)
            .env("SLURM_CONF", &self.conf)
            .stdin(Stdio::null())
            .stdout(out.try_clone()?)
            .stderr(out)
            .spawn()
            .with_context(|| format!("cannot start {name}"))?;
        self.daemons.push((name, child));
        Ok(())
    }

    /// Polls `ready` every 100 ms until it holds, failing when a daemon has died
    /// meanwhile (with the end of its log) or after `limit`.
    pub fn wait_for(
        &mut self,
        what: &str,
        limit: Duration,
        mut ready: impl FnMut(&Cluster) -> Result<bool>,
    ) -> Result<()> {
        let started = Instant::now();
        loop {
            if ready(self)? {
                return Ok(());
            }
            for (name, child) in &mut self.daemons {
                if let Ok(Some(status)) = child.try_wait() {
                    let log =
                        std::fs::read_to_string(self.dir.join("log").join(format!("{name}.out"))).unwrap_or_default();
                    bail!("{name} ended ({status}) while waiting for {what}: {}", crate::child::tail(&log, 5));
                }
            }
            if started.elapsed() > limit {
                bail!("no {what} after {} s", limit.as_secs());
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// A Slurm command that talks to this cluster.
    pub fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    /// Runs a Slurm command and returns its standard output; fails on a non-zero exit.
    pub fn output(&self, program: &str, args: &[&str]) -> Result<String> {
        let out = self.command(program).args(args).output().with_context(|| format!("cannot run {program}"))?;
        if !out.status.success() {
            bail!("{program} {} failed: {}", args.join(" "), String::from_utf8_lossy(&out.stderr).trim());
        }
        Ok(String::from_utf8_lossy(&out.stdout).into_owned())
    }

    /// Cancels every job still queued or running and waits for them to end, then stops
    /// the daemons (SIGTERM, then SIGKILL after 10 s).
    fn stop(&mut self) {
        if let Ok(jobs) = self.output("squeue", &["-h", "-o", "%A"]) {
            let ids: Vec<&str> = jobs.split_whitespace().collect();
            if !ids.is_empty() {
                let _ = self.output("scancel", &ids);
                let wait = Duration::from_secs(KILL_WAIT_S + 20);
                let _ = self.wait_for("the jobs to end", wait, |c| {
                    Ok(c.output("squeue", &["-h"]).is_ok_and(|s| s.trim().is_empty()))
                });
            }
        }
        while let Some((_, mut child)) = self.daemons.pop() {
            terminate(&mut child);
        }
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        self.stop();
    }
}

/// SIGTERM to one child, by its id, and SIGKILL if it has not ended 10 s later.
fn terminate(child: &mut Child) {
    let _ = Command::new("kill").args(["-TERM", &child.id().to_string()]).status();
    let started = Instant::now();
    while started.elapsed() < Duration::from_secs(10) {
        if let Ok(Some(_)) = child.try_wait() {
            return;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = child.kill();
    let _ = child.wait();
}

/// Stops the daemons an earlier run in `dir` left behind (killed before it could stop
/// them): each pid file's process, when it is still the daemon that wrote it.
fn stop_stale(dir: &Path) {
    let files = [("munge/munged.pid", "munged"), ("slurmctld.pid", "slurmctld"), ("slurmd.pid", "slurmd")];
    for (file, name) in files {
        let Ok(pid) = std::fs::read_to_string(dir.join(file)) else { continue };
        let pid = pid.trim();
        let comm = std::fs::read_to_string(format!("/proc/{pid}/comm")).unwrap_or_default();
        if comm.trim() == name {
            let _ = Command::new("kill").args(["-TERM", pid]).status();
            let started = Instant::now();
            while Path::new(&format!("/proc/{pid}")).exists() && started.elapsed() < Duration::from_secs(10) {
                std::thread::sleep(Duration::from_millis(100));
            }
        }
    }
}

/// `id -u munge` or `id -g munge`.
fn id(flag: &str) -> Result<u32> {
    let out = Command::new("id").args([flag, "munge"]).output().context("cannot run id")?;
    let text = String::from_utf8_lossy(&out.stdout);
    text.trim().parse().with_context(|| format!("no munge user ({})", String::from_utf8_lossy(&out.stderr).trim()))
}

/// The node's line of `slurm.conf`: what `slurmd -C` measures (CPUs, sockets, cores,
/// memory), reached over the loopback.
fn node_line() -> Result<String> {
    let out = Command::new(program("slurmd")?).arg("-C").output().context("cannot run slurmd -C")?;
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find(|l| l.starts_with("NodeName=")).context("slurmd -C printed no NodeName= line")?;
    Ok(format!("{line} NodeAddr=127.0.0.1 State=UNKNOWN"))
}

/// The `NodeName=` of a node line.
pub fn node_name(node: &str) -> &str {
    node.split_whitespace().next().and_then(|w| w.strip_prefix("NodeName=")).unwrap_or("localhost")
}

/// Two TCP ports of the loopback that nothing listens on now.
fn free_ports() -> Result<[u16; 2]> {
    let bind = || std::net::TcpListener::bind("127.0.0.1:0").context("cannot find a free port");
    let (a, b) = (bind()?, bind()?);
    Ok([a.local_addr()?.port(), b.local_addr()?.port()])
}

/// `slurm.conf` of a one-node cluster whose files all live under `dir`.
fn config(dir: &Path, node: &str, [ctld_port, slurmd_port]: [u16; 2]) -> String {
    let p = |name: &str| dir.join(name).display().to_string();
    let host = node_name(node);
    format!(
        "# A one-node cluster on localhost, written by cargo xtask cluster-test.
ClusterName=mapf-test
SlurmctldHost={host}(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={slurmd_port}
SlurmUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={socket}
StateSaveLocation={state}
SlurmdSpoolDir={spool}
SlurmctldPidFile={ctld_pid}
SlurmdPidFile={slurmd_pid}
SlurmctldLogFile={ctld_log}
SlurmdLogFile={slurmd_log}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
KillWait={KILL_WAIT_S}
MinJobAge=600
{node}
PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP
",
        socket = p("munge/socket"),
        state = p("state"),
        spool = p("spool"),
        ctld_pid = p("slurmctld.pid"),
        slurmd_pid = p("slurmd.pid"),
        ctld_log = p("log/slurmctld.log"),
        slurmd_log = p("log/slurmd.log"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_configuration_names_the_node_and_keeps_every_file_in_its_folder() {
        let node = "NodeName=box CPUs=2 Boards=1 SocketsPerBoard=1 CoresPerSocket=2 ThreadsPerCore=1 RealMemory=2000 \
                    NodeAddr=127.0.0.1 State=UNKNOWN";
        assert_eq!(node_name(node), "box");
        let text = config(Path::new("/t/c"), node, [7001, 7002]);
        assert!(text.contains("\nSlurmctldPort=7001\nSlurmdPort=7002\n"), "{text}");
        assert!(text.contains("SlurmctldHost=box(127.0.0.1)\n"), "{text}");
        assert!(text.contains("PartitionName=test Nodes=box Default=YES"), "{text}");
        assert!(text.contains(&format!("\n{node}\n")), "{text}");
        let paths: Vec<&str> =
            text.lines().filter_map(|l| l.split('=').next_back()).filter(|v| v.starts_with('/')).collect();
        assert_eq!(paths.len(), 7, "{paths:?}");
        assert!(paths.iter().all(|p| p.starts_with("/t/c/")), "{paths:?}");
        assert!(text.contains("ProctrackType=proctrack/linuxproc\n") && text.contains("TaskPlugin=task/none\n"));
    }
}
