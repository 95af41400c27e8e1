//! `validate()`: every structural invariant of the dynamic tree, checked from scratch.

use super::node::{ENLARGED, FREE, NULL};
use super::tree::DynamicTree;

impl DynamicTree {
    /// Lists every broken invariant (empty when the tree is sound): parent and child links agree, each
    /// node is reached once, heights are exact, interior boxes contain their children, ancestors of
    /// enlarged nodes are enlarged, each leaf's proxy points back to it and holds the leaf's box, fat boxes contain tight boxes,
    /// and the free lists account for every other node and proxy slot.
    pub fn validate(&self) -> Vec<String> {
        let mut problems = Vec::new();
        let n = self.nodes.len();
        let mut seen = vec![false; n];
        let mut reached = 0usize;
        let mut leaves = 0usize;
        if self.root != NULL {
            if self.root as usize >= n {
                problems.push(format!("root {} is outside the pool", self.root));
                return problems;
            }
            if self.nodes[self.root as usize].parent != NULL {
                problems.push("the root has a parent".into());
            }
            let mut stack = vec![self.root];
            while let Some(i) = stack.pop() {
                if seen[i as usize] {
                    problems.push(format!("node {i} is reached twice"));
                    continue;
                }
                seen[i as usize] = true;
                reached += 1;
                let node = &self.nodes[i as usize];
                if node.flags & FREE != 0 {
                    problems.push(format!("node {i} is in the tree and marked free"));
                }
                if node.is_leaf() {
                    leaves += 1;
                    let slot = node.child1 as usize;
                    if node.child2 != NULL {
                        problems.push(format!("leaf {i} has a second child"));
                    }
                    match self.proxies.leaf.get(slot) {
                        Some(&l) if l == i => {
                            if self.proxies.fat[slot] != node.aabb {
                                problems.push(format!(
                                    "leaf {i}: the proxy's copy of the fat box differs from the node's"
                                ));
                            }
                            let tight = &self.proxies.tight[slot];
                            if !node.aabb.contains_aabb(tight) {
                                problems.push(format!(
                                    "leaf {i}: fat box {:?} does not contain the tight box {tight:?}",
                                    node.aabb
                                ));
                            }
                        }
                        _ => problems.push(format!("leaf {i}: proxy {slot} does not point back")),
                    }
                    continue;
                }
                for c in [node.child1, node.child2] {
                    if c as usize >= n {
                        problems.push(format!("node {i}: child {c} is outside the pool"));
                        continue;
                    }
                    let child = &self.nodes[c as usize];
                    if child.parent != i {
                        problems.push(format!(
                            "node {c}: parent {} but is a child of {i}",
                            child.parent
                        ));
                    }
                    if !node.aabb.contains_aabb(&child.aabb) {
                        problems.push(format!("node {i}: box does not contain child {c}"));
                    }
                    if child.flags & ENLARGED != 0 && node.flags & ENLARGED == 0 {
                        problems.push(format!("node {c} is enlarged but its parent {i} is not"));
                    }
                    stack.push(c);
                }
                let (c1, c2) = (node.child1 as usize, node.child2 as usize);
                if c1 < n && c2 < n {
                    let expected = 1 + self.nodes[c1].height.max(self.nodes[c2].height);
                    if node.height != expected {
                        problems.push(format!(
                            "node {i}: height {} instead of {expected}",
                            node.height
                        ));
                    }
                }
            }
        }
        if reached != self.node_count as usize {
            problems.push(format!(
                "{reached} nodes reached from the root, {} allocated",
                self.node_count
            ));
        }
        let mut free = 0usize;
        let mut i = self.free_node;
        while i != NULL && free <= n {
            if i as usize >= n || seen[i as usize] {
                problems.push(format!(
                    "free list reaches node {i}, which is in the tree or outside"
                ));
                break;
            }
            if self.nodes[i as usize].flags & FREE == 0 {
                problems.push(format!("node {i} is in the free list but not marked free"));
            }
            free += 1;
            i = self.nodes[i as usize].parent;
        }
        if reached + free != n {
            problems.push(format!(
                "{reached} nodes in the tree and {free} free of {n}"
            ));
        }
        let live = self.proxies.leaf.iter().filter(|&&l| l != NULL).count();
        if live != leaves {
            problems.push(format!("{live} live proxies but {leaves} leaves"));
        }
        if live + self.proxies.free.len() != self.proxies.leaf.len() {
            problems.push("the proxy free list does not account for every free slot".into());
        }
        for &f in &self.proxies.free {
            if self.proxies.leaf.get(f as usize) != Some(&NULL) {
                problems.push(format!("proxy slot {f} is in the free list but live"));
            }
        }
        problems
    }
}
